"""stridemap: exact return maps of legged-locomotion templates."""
