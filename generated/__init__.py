"""Code emitted by ``make derive`` (derive/). Do not edit by hand."""
