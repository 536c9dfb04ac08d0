/* Event-driven DOP853 stride integrator: the control flow only.
 *
 * Compiled into one translation unit after the CasADi-generated sub-functions (see
 * stridemap/integrator.py, which also prepends the #defines below). All arithmetic of
 * the method — Runge-Kutta stages, error norm, sensitivities, event indicators,
 * transitions and their Jacobians — is in those generated functions; this file decides
 * which to call: it accepts or rejects steps (scipy's DOP853 step-size control), checks
 * the indicators for a sign change, brackets each crossing by Illinois regula falsi on
 * the partial step, applies the earliest event, and stops at `done` (apex or fault) or at
 * T_MAX. The stride is exposed through the CasADi external-function API, so Python calls
 * it like any code-generated Function.
 *
 * Required defines: NZ NP NW NE NDYN NX NL NPV NY ND IDX_CLOCK IDX_DONE TOL T_MAX MAX_STEPS
 * MAX_EVENTS SZ_ARG SZ_RES SZ_IW SZ_W, the sub-function names F_INIT F_RHS F_STEP F_JZ
 * F_ZERO_DOT F_ZERO_DDOT F_JUMP F_JUMP_JAC F_JUMP_JAC_ALONE F_FINISH F_FINISH_SENS, the driver names
 * DRIVER_MAP, DRIVER_JAC and DRIVER_STATS (the
 * counters of one map + Jacobian run), the dense sparsity patterns SP_X SP_U SP_P SP_Y SP_D
 * SP_DYDX SP_DYDU, the DOP853 tableau (its nonzeros RK_NNZ RK_COL RK_VAL, and of b RK_NB RK_BCOL RK_BVAL), the
 * rows they can change (N_MOV MOV_ROWS), the rows of the field's nonzeros (N_STEP_ROWS STEP_ROWS), the sizes NNZ_JZ NNZ_JU of their nonzeros, and the
 * products smap_jz_times and smap_ju_add, unrolled for their sparsity (integrator.py), and the
 * row patterns of the transitions' Jacobians ∂Δ_k/∂z (N_EVENTS JUMP_NNZ JUMP_PTR JUMP_COL), and
 * of the events' alone, without coinciding events (JUMP_ALONE_NNZ JUMP_ALONE_PTR JUMP_ALONE_COL).
 *
 * Return codes: 0 ok; 1 too many steps; 2 step size underflow; 3 too many events;
 * 4 event not bracketed; 10 + a sub-function failure; 20 the start apex fails the start-apex
 * checks (with F_START and N_START defined: the N_START values of F_START(x, u, p) must all be
 * > 0; nothing is integrated otherwise).
 */
#include <math.h>
#include <string.h>

#define RK_STAGES 12
#define LOOKAHEAD 2.0 /* see the step-size cap in smap_drive */
#define JUMP_W (JUMP_NNZ > JUMP_ALONE_NNZ ? JUMP_NNZ : JUMP_ALONE_NNZ)
#define OWN_W (8 * NZ + NP + 7 * NE + 2 * NZ * NTP + 2 * NZ * NW + 4 * RK_STAGES * NZ + (RK_STAGES + 2) * N_MOV * NTP \
               + NNZ_JZ + NNZ_JU + JUMP_W + NZ * NL + NZ + NL)
/* (S, S1 direction-contiguous, NZ NTP; S0, Sc column-major; Kd RK_STAGES LDK, Vm and acc LDK) */

typedef int (*smap_fn)(const casadi_real **, casadi_real **, casadi_int *, casadi_real *, int);

static int smap_call(smap_fn f, const casadi_real **arg, casadi_real **res, casadi_int *iw,
                     casadi_real *w) {
  return f(arg, res, iw, w, 0) ? 10 : 0;
}

/* root-mean-square of v[0:NDYN] / (TOL + TOL |y|): scipy's norm for the initial step */
static casadi_real smap_rms(const casadi_real *v, const casadi_real *y) {
  casadi_real s = 0;
  for (int i = 0; i < NDYN; ++i) {
    casadi_real q = v[i] / (TOL + TOL * fabs(y[i]));
    s += q * q;
  }
  return sqrt(s / NDYN);
}

/* scipy.integrate._ivp.common.select_initial_step, order 7 (the error estimator's) */
static int smap_initial_step(const casadi_real *z, const casadi_real *p, casadi_real *f0,
                             casadi_real *f1, casadi_real *zt, casadi_int *iw, casadi_real *w,
                             casadi_real *h) {
  const casadi_real *arg[SZ_ARG];
  casadi_real *res[SZ_RES];
  arg[0] = z; arg[1] = p; res[0] = f0;
  if (smap_call(F_RHS, arg, res, iw, w)) return 10;
  casadi_real d0 = smap_rms(z, z), d1 = smap_rms(f0, z);
  casadi_real h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
  if (h0 > T_MAX) h0 = T_MAX;
  for (int i = 0; i < NZ; ++i) zt[i] = z[i] + h0 * f0[i];
  arg[0] = zt; res[0] = f1;
  if (smap_call(F_RHS, arg, res, iw, w)) return 10;
  for (int i = 0; i < NDYN; ++i) f1[i] -= f0[i];
  casadi_real d2 = smap_rms(f1, z) / h0;
  casadi_real m = d1 > d2 ? d1 : d2;
  casadi_real h1 = (d1 <= 1e-15 && d2 <= 1e-15) ? fmax(1e-6, h0 * 1e-3) : pow(0.01 / m, 1.0 / 8.0);
  *h = fmin(100 * h0, h1);
  return 0;
}

/* the contact configuration of z (bit i: leg i in stance), which selects the step and stage-Jacobian
   Functions of its phase (N_CONTACT of them; 1: one Function of the full field) */
static const int smap_mode_idx[N_LEGS] = MODE_IDX;
#ifdef MODE_KIND /* legs with several constraint kinds: c = sum_i kind(mode_i) N_KINDS^i */
static const int smap_mode_kind[N_MODES] = MODE_KIND;
static casadi_real smap_contact(const casadi_real *z) {
  int c = 0, scale = 1;
  for (int i = 0; i < N_LEGS; ++i, scale *= N_KINDS) {
    int m = (int)z[smap_mode_idx[i]];
    c += smap_mode_kind[m < 0 ? 0 : m >= N_MODES ? N_MODES - 1 : m] * scale;
  }
  return c;
}
#else
static casadi_real smap_contact(const casadi_real *z) {
  int c = 0;
  if (N_CONTACT > 1)
    for (int i = 0; i < N_LEGS; ++i) c |= (z[smap_mode_idx[i]] == 1) << i;
  return c;
}
#endif

/* the nominal step Φ_s(z): new state zt and its error norm; with Y, K (may be 0) also its 12
   stage states and stage derivatives (NZ x 12 each, column-major), for the sensitivity pass, and
   with g, gd (may be 0) the indicators at zt and their time derivatives (from the step's last
   stage derivative f(zt), which the step computes anyway) */
static int smap_step(const casadi_real *z, const casadi_real *p, casadi_real s, casadi_real *zt,
                     casadi_real *err, casadi_real *Y, casadi_real *K, casadi_real *g, casadi_real *gd,
                     casadi_int *iw, casadi_real *w) {
  const casadi_real *arg[SZ_ARG];
  casadi_real *res[SZ_RES];
  casadi_real tol = TOL, c = smap_contact(z);
  arg[0] = &c; arg[1] = z; arg[2] = p; arg[3] = &s; arg[4] = &tol;
  res[0] = zt; res[1] = err; res[2] = Y; res[3] = K; res[4] = g; res[5] = gd;
  return smap_call(F_STEP, arg, res, iw, w);
}

/* the nonzeros of the tableau, row by row in column order (RK_NNZ of row s, at RK_COL, RK_VAL),
   and of b (RK_NB at RK_BCOL, RK_BVAL) */
static const int smap_rk_nnz[RK_STAGES] = RK_NNZ, smap_rk_col[RK_STAGES][RK_STAGES] = RK_COL;
static const casadi_real smap_rk_val[RK_STAGES][RK_STAGES] = RK_VAL;
static const int smap_rk_bcol[RK_NB] = RK_BCOL;
static const casadi_real smap_rk_bval[RK_NB] = RK_BVAL;
static const int smap_mov_rows[N_MOV] = MOV_ROWS;
/* the rows whose stage derivatives K_s can be nonzero (the field's nonzeros in any contact
   configuration; the others' are 0, and so is every sum of them) */
static const int smap_step_rows[N_STEP_ROWS] = STEP_ROWS;
/* The tangents S = ∂z/∂w are kept direction-contiguous through the stride: entry (row r,
   direction c) at r NTP + c, NTP >= NW + 1 (the NW directions, a lane for ∂/∂h, zero padding to
   a vector width), so that every product with a stage Jacobian is one vector operation over all
   directions. Lanes nc..NTP-1 of S are zero between steps. The CasADi Functions (init, finish)
   take S column-major (NZ x NW); it is transposed on the way in and out only.
   Kd: the tangent derivatives of one stage on the moving rows, LDK = N_MOV NTP entries (moving
   row m at m NTP). */
#define LDK (N_MOV * NTP)

/* The exact derivative of the DOP853 step of size h taken from z (stage states Y and stage
   derivatives K of that nominal step), in place: S <- ∂Φ_h/∂z · S + ∂Φ_h/∂p · P_w in the first nc
   directions, and with with_dz also dzdh = ∂Φ_h/∂h (NZ). These are the Runge-Kutta stages of
   the variational equation, Kd_s = J_s (S + h Σ_j a_sj Kd_j) + ∂f/∂u_s, with the stage Jacobians
   J_s = ∂f/∂z(Y_s) (F_JZ, one evaluation per stage shared by all directions); ∂Φ_h/∂h is the
   same recursion (lane nc) seeded with 0 and forced by the stage derivatives:
   dY_s/dh = Σ_j a_sj (K_j + h dK_j/dh), dΦ_h/dh = Σ_i b_i (K_i + h dK_i/dh). Only the rows a
   stage Jacobian can change (MOV_ROWS, the rows of ∂f/∂z and ∂f/∂u) are combined (Vm: the stage
   tangents on them, N_MOV NTP); the other rows stay those of S (their ∂/∂h lane, Σ_j a_sj K_j, is
   written into lane nc of S for the stage and cleared after). Work: Kd RK_STAGES LDK, Vm and
   acc LDK each. */
static inline __attribute__((always_inline)) int
smap_tangent_body(const int nc, const int with_dz, casadi_real *S, const casadi_real *Y,
                  const casadi_real *K, const casadi_real *p, casadi_real h, casadi_real *dzdh,
                  casadi_real *Kd, casadi_real *Vm, casadi_real *acc, casadi_real *jzv,
                  casadi_real *juv, casadi_int *iw, casadi_real *w) {
  const casadi_real *arg[SZ_ARG];
  casadi_real *res[SZ_RES];
  for (int s = 0; s < RK_STAGES; ++s) {
    if (s > 0) {
      smap_stage_sum(s, Kd, acc); /* acc = Σ_j a_sj Kd_j (the nonzero a_sj, unrolled) */
      for (int m = 0; m < N_MOV; ++m) {
        const int r = smap_mov_rows[m];
        for (int c = 0; c < NTP; ++c) Vm[m * NTP + c] = S[r * NTP + c] + h * acc[m * NTP + c];
      }
    } else {
      for (int m = 0; m < N_MOV; ++m) memcpy(Vm + m * NTP, S + smap_mov_rows[m] * NTP, NTP * sizeof(casadi_real));
    }
    if (with_dz) { /* lane nc: dY_s/dh = Σ_j a_sj K_j (+ h acc on the moving rows) */
      const int na = smap_rk_nnz[s], *col = smap_rk_col[s];
      const casadi_real *val = smap_rk_val[s];
      for (int q = 0; q < N_STEP_ROWS; ++q) { /* (lane nc of the other rows stays 0) */
        const int r = smap_step_rows[q];
        casadi_real sk = 0;
        for (int i = 0; i < na; ++i) sk += val[i] * K[col[i] * NZ + r];
        S[r * NTP + nc] = sk;
      }
      for (int m = 0; m < N_MOV; ++m) {
        const int r = smap_mov_rows[m];
        Vm[m * NTP + nc] = s > 0 ? S[r * NTP + nc] + h * acc[m * NTP + nc] : S[r * NTP + nc];
      }
    }
    casadi_real cfg = smap_contact(Y + s * NZ);
    arg[0] = &cfg; arg[1] = Y + s * NZ; arg[2] = p; res[0] = jzv; res[1] = juv;
    if (smap_call(F_JZ, arg, res, iw, w)) return 10;
    casadi_real *kd = Kd + s * LDK;
    smap_jz_times(jzv, Vm, S, kd);
    for (int c = NX; c < nc; ++c) smap_ju_add(c - NX, c, juv, kd);
  }
  smap_stage_sum(RK_STAGES, Kd, acc); /* Σ_i b_i Kd_i */
  if (with_dz) {
    memset(dzdh, 0, NZ * sizeof(casadi_real));
    for (int q = 0; q < N_STEP_ROWS; ++q) {
      const int r = smap_step_rows[q];
      casadi_real sk = 0;
      for (int i = 0; i < RK_NB; ++i) sk += smap_rk_bval[i] * K[smap_rk_bcol[i] * NZ + r];
      dzdh[r] = sk;
      S[r * NTP + nc] = 0;
    }
    for (int m = 0; m < N_MOV; ++m) dzdh[smap_mov_rows[m]] += h * acc[m * NTP + nc];
  }
  for (int m = 0; m < N_MOV; ++m) {
    const int r = smap_mov_rows[m];
    for (int c = 0; c < nc; ++c) S[r * NTP + c] += h * acc[m * NTP + c];
  }
  return 0;
}

/* smap_tangent_body with its sizes fixed at compile time (constant trip counts, which the
   compiler vectorises), with or without ∂Φ_h/∂h */
#define SMAP_TANGENT_VARIANT(NAME, NC, DZ)                                                          \
  static int NAME(casadi_real *S, const casadi_real *Y, const casadi_real *K, const casadi_real *p,  \
                  casadi_real h, casadi_real *dzdh, casadi_real *Kd, casadi_real *Vm, casadi_real *acc, \
                  casadi_real *jzv, casadi_real *juv, casadi_int *iw, casadi_real *w) {                 \
    return smap_tangent_body(NC, DZ, S, Y, K, p, h, dzdh, Kd, Vm, acc, jzv, juv, iw, w);              \
  }
SMAP_TANGENT_VARIANT(smap_tangent_w, NW, 0)
SMAP_TANGENT_VARIANT(smap_tangent_w_dz, NW, 1)

static int smap_tangent(casadi_real *S, const casadi_real *Y, const casadi_real *K, const casadi_real *p,
                        casadi_real h, casadi_real *dzdh, casadi_real *Kd, casadi_real *Vm, casadi_real *acc,
                        casadi_real *jzv, casadi_real *juv, casadi_int *iw, casadi_real *w) {
  return (dzdh ? smap_tangent_w_dz : smap_tangent_w)(S, Y, K, p, h, dzdh, Kd, Vm, acc, jzv, juv, iw, w);
}

static const int smap_jump_ptr[N_EVENTS][NZ + 1] = JUMP_PTR, smap_jump_col[N_EVENTS][JUMP_NNZ] = JUMP_COL;
static const int smap_jump_alone_ptr[N_EVENTS][NZ + 1] = JUMP_ALONE_PTR,
                 smap_jump_alone_col[N_EVENTS][JUMP_ALONE_NNZ] = JUMP_ALONE_COL;

/* The tangents across event k (the saltation update): with S the tangents at the event state,
   dz = ∂Φ_s/∂s there and the Jacobians of F_JUMP_JAC, the event time moves by
   ds/dw = −(∇_z g·S + ∂g/∂u·P_w)/(∇_z g·dz), S⁻ = S + dz ds/dw, S⁺ = ∂Δ/∂z S⁻ + ∂Δ/∂u P_w
   (jv: ∂Δ/∂z row by row in the pattern ptr, col; jp: ∂Δ/∂u, NZ x NL; gz: NZ; gp: NL).
   S and the result Sp are direction-contiguous; the first nc directions, the other lanes of Sp
   are 0. Sm: NZ of work. */
static void smap_jump_tangent(const int *ptr, const int *col, int nc, const casadi_real *S,
                              const casadi_real *dz, const casadi_real *jv, const casadi_real *jp,
                              const casadi_real *gz, const casadi_real *gp, casadi_real *Sm,
                              casadi_real *Sp) {
  casadi_real gzd = 0;
  for (int r = 0; r < NZ; ++r) gzd += gz[r] * dz[r];
  memset(Sp, 0, NZ * NTP * sizeof(casadi_real));
  for (int c = 0; c < nc; ++c) {
    casadi_real num = c >= NX ? gp[c - NX] : 0;
    for (int r = 0; r < NZ; ++r) num += gz[r] * S[r * NTP + c];
    const casadi_real ds = -num / gzd;
    for (int r = 0; r < NZ; ++r) Sm[r] = S[r * NTP + c] + dz[r] * ds;
    for (int i = 0; i < NZ; ++i) {
      casadi_real a = c >= NX ? jp[(c - NX) * NZ + i] : 0;
      for (int q = ptr[i]; q < ptr[i + 1]; ++q) a += jv[q] * Sm[col[q]];
      Sp[i * NTP + c] = a;
    }
  }
}

/* Safeguarded Newton for g_k(Φ_s(z)) = 0 on the bracket (a, b], g(a) = ga > 0 >= g(b) = gb,
   with the slope dg/ds = ∇g · f at the probe (f at Φ_s equals ∂Φ_s/∂s to the order of the
   method); a step leaving the bracket falls back to regula falsi / bisection. Returns in *s
   a point on the crossed side, -1e-15 <= g <= 0, or the crossed end once the bracket closes.
   Every probe writes its stages to Y, K (may be 0); *fresh = 1 when *s is the last probe's
   point, so that zt, Y and K hold the partial step to the event and the event needs no step of
   its own (the same Function on the same arguments: the same bits as a step taken anew). */
static int smap_locate(int k, const casadi_real *z, const casadi_real *p, casadi_real a,
                       casadi_real ga, casadi_real b, casadi_real gb, casadi_real *zt,
                       casadi_real *gt, casadi_real *gdt, casadi_real *Y, casadi_real *K,
                       casadi_int *iw, casadi_real *w, casadi_real *s, int *fresh, long *n_evals) {
  const casadi_real *arg[SZ_ARG];
  casadi_real *res[SZ_RES];
  casadi_real err;
  casadi_real ulp = 4 * 2.220446049250313e-16 * (1 + fabs(z[IDX_CLOCK]) + b);
  casadi_real xtol = 1e-15 * (1 + fabs(z[IDX_CLOCK]) + b);
  *fresh = 0;
  if (gb == 0) { *s = b; return 0; }
  casadi_real c = b - gb * (b - a) / (gb - ga);
  for (int it = 0; it < 100; ++it) {
    if (!(c > a && c < b)) c = 0.5 * (a + b);
    if (smap_step(z, p, c, zt, &err, Y, K, gt, gdt, iw, w)) return 10;
    ++*n_evals;
    casadi_real gc = gt[k], dc = gdt[k];
    if (!isfinite(gc)) return 4;
    if (gc > 0) { a = c; ga = gc; } else { b = c; gb = gc; }
    if (gc <= 0 && (gc >= -1e-15 || b - a <= xtol)) { *s = c; *fresh = 1; return 0; }
    if (b - a <= xtol) { *s = b; return 0; }
    casadi_real cn = (dc < 0 && isfinite(dc)) ? c - gc / dc : b - gb * (b - a) / (gb - ga);
    /* converged on the positive side: step a few ulps on to reach the crossed side */
    if (gc > 0 && fabs(cn - c) < ulp) cn = c + ulp;
    c = cn;
  }
  *s = b;
  return 0;
}

/* g_k(Φ_s(z)) for one partial step s (an event-search evaluation) */
static int smap_probe(int k, const casadi_real *z, const casadi_real *p, casadi_real s,
                      casadi_real *zt, casadi_real *gt, casadi_int *iw, casadi_real *w,
                      casadi_real *g, long *n_evals) {
  const casadi_real *arg[SZ_ARG];
  casadi_real *res[SZ_RES];
  casadi_real err;
  if (smap_step(z, p, s, zt, &err, 0, 0, gt, 0, iw, w)) return 10;
  ++*n_evals;
  *g = gt[k];
  return isfinite(*g) ? 0 : 4;
}

/* cubic Hermite interpolant of an indicator on the step, tau in [0, 1]; d0, d1 = h * dg/dt */
static casadi_real smap_hermite(casadi_real g0, casadi_real d0, casadi_real g1, casadi_real d1,
                                casadi_real tau) {
  casadi_real t2 = tau * tau, t3 = t2 * tau;
  return (2 * t3 - 3 * t2 + 1) * g0 + (t3 - 2 * t2 + tau) * d0 + (3 * t2 - 2 * t3) * g1 + (t3 - t2) * d1;
}

/* the interior extremum of the Hermite cubic with the smallest (want_min) or largest value */
static int smap_extremum(casadi_real g0, casadi_real d0, casadi_real g1, casadi_real d1, int want_min,
                         casadi_real *tau) {
  casadi_real A = 6 * g0 + 3 * d0 - 6 * g1 + 3 * d1, B = -6 * g0 - 4 * d0 + 6 * g1 - 2 * d1, C = d0;
  casadi_real r[2];
  int n = 0, found = 0;
  if (fabs(A) < 1e-300) {
    if (fabs(B) > 1e-300) r[n++] = -C / B;
  } else {
    casadi_real disc = B * B - 4 * A * C;
    if (disc >= 0) {
      casadi_real q = -0.5 * (B + copysign(sqrt(disc), B));
      r[n++] = q / A;
      if (q != 0) r[n++] = C / q;
    }
  }
  casadi_real best = 0;
  for (int i = 0; i < n; ++i) {
    if (!(r[i] > 0 && r[i] < 1)) continue;
    casadi_real v = smap_hermite(g0, d0, g1, d1, r[i]);
    if (!found || (want_min ? v < best : v > best)) { best = v; *tau = r[i]; found = 1; }
  }
  return found;
}

/* Does indicator k cross from > 0 to <= 0 in the step (0, h]? If so, *a, *ga, *b, *gb is a
   bracket (g(a) > 0 >= g(b)) for smap_locate. Besides a sign change of the end values, two
   cases that end values miss, found from the cubic Hermite interpolant (values and slopes at
   both ends; the slopes come free with the right-hand side at the step ends):
   - the indicator starts at zero (|g0| <= ZERO_START, of either sign: the rounding residue
     of a transition) and rising, as a lifted-off leg's re-touch indicator does, and ends
     <= 0: it went positive and came back (a bracket from 0 would find the spurious root at
     the start);
   - both ends positive with an interior dip below zero (a grazing event inside the step).
   Each is confirmed by exact partial steps before it counts. Returns 1 with a bracket, 2 with the
   event's time in *b (the first case, when no partial step finds the indicator positive), 0 for
   no crossing, or minus a failure code. */
#define ZERO_START 1e-12
static int smap_bracket(int k, const casadi_real *z, const casadi_real *p, casadi_real h,
                        casadi_real g0, casadi_real gd0, casadi_real gdd0, casadi_real g1, casadi_real gd1,
                        casadi_real *a, casadi_real *ga, casadi_real *b, casadi_real *gb,
                        casadi_real *zt, casadi_real *gt, casadi_int *iw, casadi_real *w,
                        long *n_evals) {
  casadi_real tau, g;
  int rc;
  if (g1 <= 0 && fabs(g0) <= ZERO_START && gd0 > 0) {
    /* started at zero, rising: find a point where it is positive */
    casadi_real s = smap_extremum(g0, h * gd0, g1, h * gd1, 0, &tau) ? tau * h : 0.5 * h;
    for (int j = 0; j < 40; ++j, s *= 0.5) {
      if ((rc = smap_probe(k, z, p, s, zt, gt, iw, w, &g, n_evals))) return -rc;
      if (g > 0) {
        *a = s; *ga = g; *b = h; *gb = g1;
        return 1;
      }
    }
    /* never positive down to 2^-39 of the probe, yet <= 0 at the step's end: its hump is below
       the rounding of the indicator (a stance whose compression is below the resolution of the
       leg length). It returns to zero, as a parabola g ~ ġ s + g̈ s²/2 predicts, at 2 ġ/|g̈| (gdd0
       = g̈ at the start, 0 if unknown): the event is there, or at the step's end if that comes
       first (2 = located, *b). Taking it for no crossing held such a leg in stance under tension
       until its hip hit the ground; taking it at the start put a re-touch before an apex that
       comes 1e-14 s after the lift-off, half-way up the hump. */
    *b = (gdd0 < 0 && 2 * gd0 / -gdd0 < h) ? 2 * gd0 / -gdd0 : h;
    return 2;
  }
  if (g0 > 0 && g1 <= 0) {
    *a = 0; *ga = g0; *b = h; *gb = g1;
    return 1;
  }
  if (g0 > 0 && g1 > 0 && smap_extremum(g0, h * gd0, g1, h * gd1, 1, &tau) &&
      smap_hermite(g0, h * gd0, g1, h * gd1, tau) < 0) {
    if ((rc = smap_probe(k, z, p, tau * h, zt, gt, iw, w, &g, n_evals))) return -rc;
    if (g <= 0) {
      *a = 0; *ga = g0; *b = tau * h; *gb = g;
      return 1;
    }
  }
  return 0;
}

/* Is the indicator (g0, gd0) of the event just applied, at the state its own transition left
   (time now), still at that event's zero? A regime or power-flow event toggles its leg's flag and
   its indicator becomes the negated one (±g), whose zero was located on the crossed side
   (-1e-15 <= g <= 0, or within the closed bracket), so the transition leaves it at the residue
   >= 0. Where the new regime drives it straight down again (the robot's hip at ω = 0, where the
   drive's efficiency changes side: a stall the drive model has no regime for), the sign checks
   took that residue for a crossing and applied the same event again a femtosecond later,
   toggling the flag back; the indicator was then exactly 0 and falling, which no check takes for
   a crossing, and the leg kept, for the rest of its stance, the regime its indicator
   contradicts. As on the interpreted paths (a crossing that starts within rounding of zero after
   a restart is not detected there; coinciding events of other legs are the transitions' own, see
   core.coincidence), an event does not cross again from its own transition: it is taken once,
   and its indicator counts as 0 for the next step. At its zero: within ZERO_START, or its zero
   (linear prediction) within 1e-12 s (a steep indicator, whose bracket closes at a larger
   residue). */
static int smap_reapplied(casadi_real g0, casadi_real gd0, casadi_real now) {
  return g0 > 0 && gd0 < 0 && (g0 <= ZERO_START || g0 <= -gd0 * 1e-12 * (1 + fabs(now)));
}

#ifdef F_START
/* the start-apex checks (touchdown indicators, hip heights; the caller reports which fails):
   0 if all N_START values of F_START(x, u, p) are > 0, else 20. F_START is compiled in a unit of
   its own without fused multiply-adds (compiled.EXACT_PRAGMA): its values are CasADi's own, so a
   start on the boundary of a check is refused exactly where the interpreted path refuses it.
   Not inlined: the driver's own code is compiled as it is without the checks (the same bits). */
static __attribute__((noinline)) int smap_start_checks(const casadi_real **arg, casadi_int *iw, casadi_real *w) {
  casadi_real *res[SZ_RES];
  casadi_real chk[N_START];
  res[0] = chk;
  if (smap_call(F_START, arg, res, iw, w)) return 10;
  for (int i = 0; i < N_START; ++i)
    if (!(chk[i] > 0)) return 20;
  return 0;
}
#endif

/* stats (optional, NSTATS entries): accepted steps, rejected steps, events, event-search steps,
   sensitivity steps, right-hand-side evaluations (nominal), tangent evaluations (stage Jacobians,
   each applied to all directions), transitions whose Jacobian included coinciding events, partial
   steps to an event taken anew (not the event search's last probe). sens: 0 the map only, 1 also
   the tangents of (x, u). */
#define NSTATS 9

static int smap_drive(const casadi_real **in, casadi_real **out, casadi_int *iw, casadi_real *w,
                      int sens, casadi_real *stats) {
  const casadi_real *arg[SZ_ARG];
  casadi_real *res[SZ_RES];
  casadi_real *z = w; w += NZ;
  casadi_real *z1 = w; w += NZ;
  casadi_real *zt = w; w += NZ;
  casadi_real *z0 = w; w += NZ;
  casadi_real *zev = w; w += NZ; /* the state at a located event, from its last probe */
  casadi_real *dz = w; w += NZ;
  casadi_real *f0 = w; w += NZ;
  casadi_real *f1 = w; w += NZ;
  casadi_real *p = w; w += NP;
  casadi_real *g0 = w; w += NE;
  casadi_real *g1 = w; w += NE;
  casadi_real *gd0 = w; w += NE;
  casadi_real *gd1 = w; w += NE;
  casadi_real *gt = w; w += NE;
  casadi_real *gdt = w; w += NE;
  casadi_real *gdd0 = w; w += NE; /* g̈ at the step's start: after an event; 0 (unknown) otherwise */
  casadi_real *S = w; w += NZ * NTP;  /* the tangents, direction-contiguous */
  casadi_real *S1 = w; w += NZ * NTP;
  casadi_real *S0 = w; w += NZ * NW;   /* column-major: ∂z0/∂w, and S for F_FINISH_SENS */
  casadi_real *Sc = w; w += NZ * NW;
  casadi_real *Ytr = w; w += RK_STAGES * NZ; /* the trial step's stages, reused by its tangents */
  casadi_real *Ktr = w; w += RK_STAGES * NZ;
  casadi_real *Yev = w; w += RK_STAGES * NZ; /* the partial step's to an event */
  casadi_real *Kev = w; w += RK_STAGES * NZ;
  casadi_real *Kd = w; w += RK_STAGES * LDK;
  casadi_real *Vm = w; w += LDK;
  casadi_real *acc = w; w += LDK;
  casadi_real *jzv = w; w += NNZ_JZ;
  casadi_real *juv = w; w += NNZ_JU;
  casadi_real *jvj = w; w += JUMP_W; /* the Jacobians of a transition */
  casadi_real *jpj = w; w += NZ * NL;
  casadi_real *gzj = w; w += NZ;
  casadi_real *gpj = w; w += NL;
  const int nc = NW;
  casadi_real *t;
  casadi_real h, err;
  int rc, rejected = 0;
  int applied = -1; /* the event whose transition the current step starts from (-1: none) */
  long n_steps = 0, n_events = 0, n_rejected = 0, n_locate = 0, n_sens = 0, n_cascaded = 0, n_restep = 0;

  arg[0] = in[0]; arg[1] = in[1]; arg[2] = in[2];
#ifdef F_START
  if ((rc = smap_start_checks(arg, iw, w))) return rc;
#endif
  res[0] = z0; res[1] = p; res[2] = S0;
  if (smap_call(F_INIT, arg, res, iw, w)) return 10;
  memcpy(z, z0, NZ * sizeof(casadi_real));
  memset(S, 0, NZ * NTP * sizeof(casadi_real));
  if (sens)
    for (int c = 0; c < nc; ++c)
      for (int r = 0; r < NZ; ++r) S[r * NTP + c] = S0[c * NZ + r];
  arg[0] = z; arg[1] = p; res[0] = g0; res[1] = gd0;
  if (smap_call(F_ZERO_DOT, arg, res, iw, w)) return 10;
  memset(gdd0, 0, NE * sizeof(casadi_real));
  if ((rc = smap_initial_step(z, p, f0, f1, zt, iw, w, &h))) return rc;

  while (z[IDX_DONE] < 0.5) {
    casadi_real now = z[IDX_CLOCK];
    if (T_MAX - now <= 10 * 2.220446049250313e-16 * fmax(1.0, fabs(now))) break;
    if (h > T_MAX - now) h = T_MAX - now;
#ifdef MAX_STEP_SIZE /* a cap on the step (compile_stride(max_step=)): the tangents' fast modes */
    if (h > MAX_STEP_SIZE) h = MAX_STEP_SIZE;
#endif
    /* the event just applied does not cross again from its own transition (see smap_reapplied) */
    if (applied >= 0 && smap_reapplied(g0[applied], gd0[applied], now)) g0[applied] = 0;
    /* look-ahead cap: no step ends more than LOOKAHEAD times beyond the linear prediction of the
       crossing of an indicator that is positive and falling. In a ballistic flight the error
       estimate vanishes and the step grows tenfold per step, to a fifth of a second or more, and
       a lifted leg's re-touch indicator may dip below zero and rise again within such a step,
       too far from a cubic for the Hermite check to see it (Scout II at 3.5 m/s, 270 deg/s,
       touchdown 30/45 deg: a 0.30 s step over a re-touch at 0.555 s). With the cap, a crossing
       the slope predicts lies inside the step, where the sign check finds it. */
    for (int k = 0; k < NE; ++k)
      if (g0[k] > 0 && gd0[k] < 0 && LOOKAHEAD * g0[k] < -gd0[k] * h)
        h = fmax(LOOKAHEAD * g0[k] / -gd0[k], 1e-12 * (1 + fabs(now)));
    if (!(h > 10 * 2.220446049250313e-16 * fmax(1.0, fabs(now)))) return 2;
    if (++n_steps > MAX_STEPS) return 1;
    if (smap_step(z, p, h, z1, &err, sens ? Ytr : 0, sens ? Ktr : 0, g1, gd1, iw, w)) return 10;
    if (!(err <= 1)) { /* rejected (a NaN error is rejected too) */
      h *= isfinite(err) ? fmax(0.2, 0.9 * pow(err, -1.0 / 8.0)) : 0.2;
      rejected = 1;
      ++n_rejected;
      continue;
    }
    int kbest = -1, kfresh = -1; /* kfresh: the event whose partial step zev, Yev, Kev hold */
    casadi_real sbest = h;
    for (int k = 0; k < NE; ++k) {
      casadi_real a, ga, b, gb;
      int found = smap_bracket(k, z, p, h, g0[k], gd0[k], gdd0[k], g1[k], gd1[k], &a, &ga, &b, &gb, zt, gt, iw,
                               w, &n_locate);
      if (found < 0) return -found;
      if (found) {
        casadi_real s = b;
        if (found == 1) {
          int fresh;
          if ((rc = smap_locate(k, z, p, a, ga, b, gb, zt, gt, gdt, sens ? Yev : 0, sens ? Kev : 0, iw, w, &s,
                                &fresh, &n_locate))) return rc;
          kfresh = fresh ? k : -1;   /* (its probes overwrote the stages of an earlier event's) */
          if (fresh) memcpy(zev, zt, NZ * sizeof(casadi_real));
        }
        if (kbest < 0 || s < sbest) { kbest = k; sbest = s; }
      }
    }
    if (kbest >= 0) {
      casadi_real kk = kbest;
      /* the state at the event from the nominal step, so that the map with and without the
         Jacobian follows the same trajectory to the last bit: the located event's last probe,
         or else the partial step taken here */
      if (kfresh == kbest) memcpy(zt, zev, NZ * sizeof(casadi_real));
      else if (smap_step(z, p, sbest, zt, &err, sens ? Yev : 0, sens ? Kev : 0, 0, 0, iw, w)) return 10;
      else ++n_restep;
      /* the state after the transition from F_JUMP in both runs, so that the map with and without
         the Jacobian is the same to the last bit (F_JUMP_JAC's copy of it is other code, which
         the compiler may round differently); `cascaded` > 0: another leg's event coincided */
      casadi_real cascaded;
      arg[0] = &kk; arg[1] = zt; arg[2] = p; res[0] = z; res[1] = &cascaded;
      if (smap_call(F_JUMP, arg, res, iw, w)) return 10;
      if (sens) {
        if ((rc = smap_tangent(S, Yev, Kev, p, sbest, dz, Kd, Vm, acc, jzv, juv, iw, w))) return rc;
        ++n_sens;
        /* the Jacobians of the event alone, unless another event coincided: equal there, and
           a twentieth of the code of the whole transition's, which differentiates the cascade */
        int alone = !(cascaded > 0);
        n_cascaded += !alone;
        arg[0] = &kk; arg[1] = zt; arg[2] = p;
        res[0] = z1; res[1] = jvj; res[2] = jpj; res[3] = gzj; res[4] = gpj; /* (its state: unused) */
        if (smap_call(alone ? F_JUMP_JAC_ALONE : F_JUMP_JAC, arg, res, iw, w)) return 10;
        smap_jump_tangent(alone ? smap_jump_alone_ptr[kbest] : smap_jump_ptr[kbest],
                          alone ? smap_jump_alone_col[kbest] : smap_jump_col[kbest], nc, S, dz, jvj, jpj,
                          gzj, gpj, f1, S1);
        t = S; S = S1; S1 = t;
      }
      rejected = 0;
      applied = kbest;
      arg[0] = z; arg[1] = p; res[0] = g0; res[1] = gd0; res[2] = gdd0;
      if (smap_call(F_ZERO_DDOT, arg, res, iw, w)) return 10;
      if (++n_events > MAX_EVENTS) return 3;
      /* the step size is kept, but capped at half the time to the predicted peak of every
         indicator that starts at zero and rises while curving down (g ~ ġ s + g̈ s²/2): a
         stance or flight shorter than one step is then resolved by the sign checks */
      /* (not below 1e-12 s: a hump that short is below the resolution of any indicator) */
      for (int k = 0; k < NE; ++k)
        if (fabs(g0[k]) <= ZERO_START && gd0[k] > 0 && gdd0[k] < 0 && isfinite(gdd0[k]))
          h = fmin(h, fmax(0.5 * gd0[k] / -gdd0[k], 1e-12 * (1 + fabs(z[IDX_CLOCK]))));
      continue;
    }
    if (sens) {
      if ((rc = smap_tangent(S, Ytr, Ktr, p, h, 0, Kd, Vm, acc, jzv, juv, iw, w))) return rc;
      ++n_sens;
    }
    t = z; z = z1; z1 = t;
    applied = -1;
    t = g0; g0 = g1; g1 = t;
    t = gd0; gd0 = gd1; gd1 = t;
    memset(gdd0, 0, NE * sizeof(casadi_real));
    casadi_real fac = err == 0 ? 10.0 : fmin(10.0, 0.9 * pow(err, -1.0 / 8.0));
    if (rejected) fac = fmin(1.0, fac);
    rejected = 0;
    h *= fac;
  }
  if (stats) {
    long n_nominal = n_steps + n_locate + n_restep;
    stats[0] = n_steps - n_rejected; stats[1] = n_rejected; stats[2] = n_events;
    stats[3] = n_locate; stats[4] = n_sens;
    stats[5] = 2 + (RK_STAGES + 1) * n_nominal; stats[6] = RK_STAGES * n_sens;
    stats[7] = n_cascaded; stats[8] = n_restep;
  }
  if (sens) {
    for (int c = 0; c < NW; ++c)
      for (int r = 0; r < NZ; ++r) Sc[c * NZ + r] = S[r * NTP + c];
    arg[0] = z; arg[1] = Sc; arg[2] = z0; arg[3] = S0; arg[4] = in[2];
    res[0] = out[0]; res[1] = out[1]; res[2] = out[2]; res[3] = out[3];
    return smap_call(F_FINISH_SENS, arg, res, iw, w);
  }
  arg[0] = z; arg[1] = z0; arg[2] = in[2];
  res[0] = out[0]; res[1] = out[1];
  return smap_call(F_FINISH, arg, res, iw, w);
}

/* ---- CasADi external-function API for the two drivers ---------------------------------- */
static const casadi_int smap_sp_x[] = SP_X, smap_sp_u[] = SP_U, smap_sp_p[] = SP_P;
static const casadi_int smap_sp_y[] = SP_Y, smap_sp_d[] = SP_D;
static const casadi_int smap_sp_dydx[] = SP_DYDX, smap_sp_dydu[] = SP_DYDU;
static const casadi_int smap_sp_stats[] = {NSTATS, 1, 0, NSTATS, 0, 1, 2, 3, 4, 5, 6, 7, 8};

#define SMAP_CAT2(a, b) a##b
#define SMAP_CAT(a, b) SMAP_CAT2(a, b)

#define SMAP_API(NAME, NOUT, SENS, STATS)                                                            \
  CASADI_SYMBOL_EXPORT casadi_int SMAP_CAT(NAME, _n_in)(void) { return 3; }                   \
  CASADI_SYMBOL_EXPORT casadi_int SMAP_CAT(NAME, _n_out)(void) { return NOUT; }               \
  CASADI_SYMBOL_EXPORT const char *SMAP_CAT(NAME, _name_in)(casadi_int i) {                   \
    return i == 0 ? "x" : i == 1 ? "u" : i == 2 ? "p" : 0;                                    \
  }                                                                                           \
  CASADI_SYMBOL_EXPORT const char *SMAP_CAT(NAME, _name_out)(casadi_int i) {                  \
    if (STATS) return i == 0 ? "stats" : 0;                                                   \
    return i == 0 ? "Y" : i == 1 ? "D" : (i == 2 && NOUT > 2) ? "dYdx" : (i == 3 && NOUT > 3) ? "dYdu" : 0; \
  }                                                                                           \
  CASADI_SYMBOL_EXPORT const casadi_int *SMAP_CAT(NAME, _sparsity_in)(casadi_int i) {         \
    return i == 0 ? smap_sp_x : i == 1 ? smap_sp_u : i == 2 ? smap_sp_p : 0;                  \
  }                                                                                           \
  CASADI_SYMBOL_EXPORT const casadi_int *SMAP_CAT(NAME, _sparsity_out)(casadi_int i) {        \
    if (STATS) return i == 0 ? smap_sp_stats : 0;                                             \
    return i == 0 ? smap_sp_y : i == 1 ? smap_sp_d : (i == 2 && NOUT > 2) ? smap_sp_dydx      \
         : (i == 3 && NOUT > 3) ? smap_sp_dydu : 0;                                           \
  }                                                                                           \
  CASADI_SYMBOL_EXPORT int SMAP_CAT(NAME, _work)(casadi_int *sz_arg, casadi_int *sz_res,      \
                                                 casadi_int *sz_iw, casadi_int *sz_w) {       \
    if (sz_arg) *sz_arg = 3;                                                                  \
    if (sz_res) *sz_res = NOUT;                                                               \
    if (sz_iw) *sz_iw = SZ_IW;                                                                \
    if (sz_w) *sz_w = OWN_W + SZ_W + (STATS ? NY + ND + NY * (NX + NL) : 0);                                                           \
    return 0;                                                                                 \
  }                                                                                           \
  CASADI_SYMBOL_EXPORT int NAME(const casadi_real **arg, casadi_real **res, casadi_int *iw,   \
                                casadi_real *w, int mem) {                                    \
    (void)mem;                                                                                \
    if (STATS) {                                                                              \
      casadi_real *Y = w, *D = w + NY, *J = w + NY + ND, *JU = w + NY + ND + NY * NX;         \
      casadi_real *o[4] = {Y, D, J, JU};                                                      \
      return smap_drive(arg, o, iw, w + NY + ND + NY * (NX + NL), 1, res[0]);               \
    }                                                                                         \
    return smap_drive(arg, res, iw, w, SENS, 0);                                                 \
  }

SMAP_API(DRIVER_MAP, 2, 0, 0)
SMAP_API(DRIVER_JAC, 4, 1, 0)
SMAP_API(DRIVER_STATS, 1, 1, 1)
