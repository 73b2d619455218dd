/* Damped, bound-aware Newton on the KKT equations of geckoopt.held_set_newton, compiled.
 *
 * The same iteration as held_set_newton._newton / _polish (numpy), step for step: this
 * file is appended to CasADi's generated C code of kkt_function (held_set_kkt: (z, par) ->
 * [F | dF/dz], 48 x 49 dense, column-major) and compiled once per machine
 * (geckoopt.compiled).  The numpy version stays the reference and the fallback without
 * a C compiler; tests/test_held_set_newton.py checks that both agree.
 */
#include <math.h>
#include <string.h>

#define HSN_NZ 48
#define HSN_NX 13
#define HSN_OUT (HSN_NZ * (HSN_NZ + 1))

typedef struct {
  const double *par;
  double *w;          /* CasADi work vector */
  casadi_int *iw;
  const casadi_real **arg;
  casadi_real **res;
  long long calls;
} hsn_ctx;

/* doubles and integers of work the caller provides (see hsn_newton) */
CASADI_SYMBOL_EXPORT void hsn_work_size(long long *n_real, long long *n_int) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  held_set_kkt_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  *n_real = (long long) sz_w + 2 * HSN_OUT + HSN_NZ * HSN_NZ + 2 * HSN_NZ;
  /* arg and res pointer arrays live in the integer block (8 bytes each) */
  *n_int = (long long) sz_iw + (long long) sz_arg + (long long) sz_res;
}

/* the CasADi work vectors in the caller's blocks (layout of hsn_work_size) */
static void hsn_ctx_init(hsn_ctx *c, const double *par, double *work, long long *iwork, long long calls) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  held_set_kkt_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  c->par = par;
  c->w = work;
  c->iw = (casadi_int *) iwork;
  c->arg = (const casadi_real **) (iwork + sz_iw);
  c->res = (casadi_real **) (iwork + sz_iw + sz_arg);
  c->calls = calls;
}

static int hsn_eval(hsn_ctx *c, const double *z, double *out) {
  c->arg[0] = z;
  c->arg[1] = c->par;
  c->res[0] = out;
  c->calls++;
  return held_set_kkt(c->arg, c->res, c->iw, c->w, 0);
}

static double hsn_norm(const double *v) {
  double s = 0.0;
  int i;
  for (i = 0; i < HSN_NZ; ++i) s += v[i] * v[i];
  return sqrt(s);
}

/* x = -J^{-1} F for out = [F | J].  Unknowns whose row and column of J are both the unit
 * vector (masked-out multipliers: "mu = 0") decouple, x_i = -F_i; the rest (~30 of 48) is
 * solved by LU with partial pivoting, column-oriented so that inner loops run over
 * contiguous memory and skip zeros.  Returns 1 if singular. */
static int hsn_solve(const double *out, double *A, double *x) {
  int i, j, k, n = 0, N = HSN_NZ, idx[HSN_NZ];
  double b[HSN_NZ];
  const double *J = out + N;
  for (i = 0; i < N; ++i) {
    int unit = J[i + N * i] == 1.0;
    for (j = 0; j < N && unit; ++j) if (j != i && (J[i + N * j] != 0.0 || J[j + N * i] != 0.0)) unit = 0;
    if (unit) x[i] = -out[i];
    else idx[n++] = i;
  }
  for (j = 0; j < n; ++j) for (i = 0; i < n; ++i) A[i + n * j] = J[idx[i] + N * idx[j]];
  for (i = 0; i < n; ++i) b[i] = -out[idx[i]];
  for (k = 0; k < n; ++k) {
    int p = k;
    double amax = fabs(A[k + n * k]), *ck = A + n * k, d;
    for (i = k + 1; i < n; ++i) {
      double v = fabs(ck[i]);
      if (v > amax) { amax = v; p = i; }
    }
    if (amax == 0.0 || !isfinite(amax)) return 1;
    if (p != k) {
      for (j = 0; j < n; ++j) { double t = A[k + n * j]; A[k + n * j] = A[p + n * j]; A[p + n * j] = t; }
      { double t = b[k]; b[k] = b[p]; b[p] = t; }
    }
    d = ck[k];
    for (i = k + 1; i < n; ++i) ck[i] /= d;          /* multipliers, stored in column k */
    for (j = k + 1; j < n; ++j) {
      double *cj = A + n * j, akj = cj[k];
      if (akj == 0.0) continue;
      for (i = k + 1; i < n; ++i) cj[i] -= ck[i] * akj;
    }
    if (b[k] != 0.0) for (i = k + 1; i < n; ++i) b[i] -= ck[i] * b[k];
  }
  for (i = n - 1; i >= 0; --i) {
    double *ci = A + n * i;
    b[i] /= ci[i];
    if (b[i] != 0.0) for (j = 0; j < i; ++j) b[j] -= ci[j] * b[i];
  }
  for (i = 0; i < n; ++i) x[idx[i]] = b[i];
  for (i = 0; i < N; ++i) if (!isfinite(x[i])) return 1;
  return 0;
}

/* Full Newton steps while ||F|| halves (held_set_newton._polish). */
static void hsn_polish(hsn_ctx *c, double *z, double *out, double *nr, double *zt, double *outt,
                       double *A, double *dz, int steps) {
  int s, i;
  for (s = 0; s < steps; ++s) {
    double nt;
    if (hsn_solve(out, A, dz)) break;
    for (i = 0; i < HSN_NZ; ++i) zt[i] = z[i] + dz[i];
    hsn_eval(c, zt, outt);
    nt = hsn_norm(outt);
    if (!(nt < 0.5 * *nr)) break;
    memcpy(z, zt, sizeof(double) * HSN_NZ);
    memcpy(out, outt, sizeof(double) * HSN_OUT);
    *nr = nt;
  }
}

/* held_set_newton._newton.  z (in: start, out: last iterate), out: [F | dF/dz] at z,
 * box: 13 flags (a free length variable whose bounds stop a step), limit: give up once
 * *calls passes it (< 0: no limit), block: (index, 0 = lb / 1 = ub) of the bound met.
 * Returns 0 ok, 1 bound, 2 fail. */
CASADI_SYMBOL_EXPORT int hsn_newton(double *z, const double *par, double tol, int max_iter,
                                    const double *lbx, const double *ubx, const int *box,
                                    long long limit, double *out, long long *calls, int *block,
                                    double *work, long long *iwork) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  hsn_ctx c;
  double *zt, *outt, *A, *dz, nr;
  int it, i;
  held_set_kkt_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  hsn_ctx_init(&c, par, work, iwork, *calls);
  outt = work + sz_w;
  A = outt + HSN_OUT;
  zt = A + HSN_NZ * HSN_NZ;
  dz = zt + HSN_NZ;
  block[0] = -1;
  block[1] = 0;

  hsn_eval(&c, z, out);
  nr = hsn_norm(out);
  for (it = 0; it < max_iter; ++it) {
    double tb = INFINITY, tl_min = INFINITY, tu_min = INFINITY, t;
    int i_l = 0, i_u = 0, ok = 0;
    if (nr <= tol) {
      hsn_polish(&c, z, out, &nr, zt, outt, A, dz, 2);
      *calls = c.calls;
      return 0;
    }
    if (limit >= 0 && c.calls > limit) { *calls = c.calls; return 2; }
    if (hsn_solve(out, A, dz)) { *calls = c.calls; return 2; }
    /* the first bound of a free length the step would cross (np.argmin: first minimum) */
    for (i = 0; i < HSN_NX; ++i) {
      if (!box[i]) continue;
      if (dz[i] < 0) {
        double v = (lbx[i] - z[i]) / dz[i];
        if (v < tl_min) { tl_min = v; i_l = i; }
      } else if (dz[i] > 0) {
        double v = (ubx[i] - z[i]) / dz[i];
        if (v < tu_min) { tu_min = v; i_u = i; }
      }
    }
    tb = tl_min < tu_min ? tl_min : tu_min;
    if (tb < 1.0) {
      int k = tl_min <= tu_min ? i_l : i_u;
      double s = tb > 0.0 ? tb : 0.0;
      for (i = 0; i < HSN_NZ; ++i) z[i] += s * dz[i];
      z[k] = tl_min <= tu_min ? lbx[k] : ubx[k];
      block[0] = k;
      block[1] = tl_min <= tu_min ? 0 : 1;
      hsn_eval(&c, z, out);
      *calls = c.calls;
      return 1;
    }
    for (t = 1.0; t >= 1e-3; t *= 0.5) {
      double nt;
      for (i = 0; i < HSN_NZ; ++i) zt[i] = z[i] + t * dz[i];
      hsn_eval(&c, zt, outt);
      nt = hsn_norm(outt);
      if (isfinite(nt) && nt <= (1 - 1e-4 * t) * nr) { ok = 1; nr = nt; break; }
    }
    if (!ok) { *calls = c.calls; return 2; }
    memcpy(z, zt, sizeof(double) * HSN_NZ);
    memcpy(out, outt, sizeof(double) * HSN_OUT);
  }
  if (nr <= tol) {
    hsn_polish(&c, z, out, &nr, zt, outt, A, dz, 2);
    *calls = c.calls;
    return 0;
  }
  *calls = c.calls;
  return 2;
}

/* One evaluation of held_set_kkt: out = [F | dF/dz] at (z, par). */
CASADI_SYMBOL_EXPORT int hsn_kkt(const double *z, const double *par, double *out, double *work,
                                 long long *iwork) {
  hsn_ctx c;
  hsn_ctx_init(&c, par, work, iwork, 0);
  return hsn_eval(&c, z, out);
}

/* ------------------------------------------------------------------------------------
 * The whole of held_set_newton.solve_held_set (rounds of the primal-dual active set,
 * start multipliers, kink offsets, certificate), the numpy version line for line.
 * Small dense linear algebra: one-sided Jacobi SVD (least squares of minimum norm with
 * numpy's cut-off, null spaces) and cyclic Jacobi eigenvalues; all matrices here are at
 * most 48 x 48, column-major.
 * ------------------------------------------------------------------------------------ */
#define HSN_NMU 35
static const double HSN_DEG = 57.29577951308232;   /* 180/pi, as numpy's 180.0/np.pi */
static const double HSN_EPS = 2.220446049250313e-16;

/* a (m x n, column-major) -> columns U*Sigma (in place), v (n x n): a = U Sigma V^T */
static void hsn_svd(int m, int n, double *a, double *v, double *sv) {
  int i, p, q, sweep;
  for (i = 0; i < n * n; ++i) v[i] = 0.0;
  for (i = 0; i < n; ++i) v[i + n * i] = 1.0;
  for (sweep = 0; sweep < 80; ++sweep) {
    int rotated = 0;
    double big = 0.0;
    for (p = 0; p < n; ++p) {
      double s2 = 0.0;
      for (i = 0; i < m; ++i) s2 += a[i + m * p] * a[i + m * p];
      if (s2 > big) big = s2;
    }
    for (p = 0; p < n - 1; ++p) {
      for (q = p + 1; q < n; ++q) {
        double al = 0.0, be = 0.0, ga = 0.0, zeta, t, c, s;
        double *ap = a + m * p, *aq = a + m * q;
        for (i = 0; i < m; ++i) { al += ap[i] * ap[i]; be += aq[i] * aq[i]; ga += ap[i] * aq[i]; }
        /* converged pair, or a column at rounding level (rank deficiency: rotating it
         * against the others only stirs rounding errors, and would never stop) */
        if (ga == 0.0 || fabs(ga) <= 1e-15 * sqrt(al * be) || (al < 1e-30 * big || be < 1e-30 * big)) continue;
        rotated = 1;
        zeta = (be - al) / (2.0 * ga);
        t = (zeta >= 0 ? 1.0 : -1.0) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
        c = 1.0 / sqrt(1.0 + t * t);
        s = c * t;
        for (i = 0; i < m; ++i) { double x = ap[i], y = aq[i]; ap[i] = c * x - s * y; aq[i] = s * x + c * y; }
        for (i = 0; i < n; ++i) {
          double x = v[i + n * p], y = v[i + n * q];
          v[i + n * p] = c * x - s * y;
          v[i + n * q] = s * x + c * y;
        }
      }
    }
    if (!rotated) break;
  }
  for (p = 0; p < n; ++p) {
    double s2 = 0.0;
    for (i = 0; i < m; ++i) s2 += a[i + m * p] * a[i + m * p];
    sv[p] = sqrt(s2);
  }
}

/* x (n) = argmin ||A x - b|| of least norm (numpy.linalg.lstsq, rcond=None: singular
 * values up to eps * max(m, n) * s_max count as 0); A m x n column-major.  The one-sided
 * Jacobi SVD orthogonalises the fewer of A's columns (n <= m: A V = C Sigma-scaled, x =
 * sum_j v_j (c_j . b) / s_j^2) or of its rows (n > m: A^T W = C, x = sum_j c_j (w_j . b) /
 * s_j^2): rotating many dependent vectors of a small space converges slowly.
 * at: n*m, v: min(m,n)^2, sv: min(m,n) doubles of work */
static void hsn_lstsq(int m, int n, const double *a, const double *b, double *x, double *at, double *v,
                      double *sv) {
  int i, j, r = m < n ? m : n;
  double smax = 0.0, cut;
  for (j = 0; j < n; ++j) x[j] = 0.0;
  if (m == 0 || n == 0) return;
  if (n <= m) {
    memcpy(at, a, sizeof(double) * m * n);
    hsn_svd(m, n, at, v, sv);
  } else {
    for (i = 0; i < m; ++i) for (j = 0; j < n; ++j) at[j + n * i] = a[i + m * j];
    hsn_svd(n, m, at, v, sv);
  }
  for (j = 0; j < r; ++j) if (sv[j] > smax) smax = sv[j];
  cut = HSN_EPS * (m > n ? m : n) * smax;
  for (j = 0; j < r; ++j) {
    double cb = 0.0;
    if (!(sv[j] > cut)) continue;
    if (n <= m) {
      for (i = 0; i < m; ++i) cb += at[i + m * j] * b[i];
      cb /= sv[j] * sv[j];
      for (i = 0; i < n; ++i) x[i] += v[i + n * j] * cb;
    } else {
      for (i = 0; i < m; ++i) cb += v[i + m * j] * b[i];
      cb /= sv[j] * sv[j];
      for (i = 0; i < n; ++i) x[i] += at[i + n * j] * cb;
    }
  }
}

/* least eigenvalue of the symmetric k x k matrix a (column-major, destroyed) */
static double hsn_min_eig(int k, double *a) {
  int p, q, i, sweep;
  double lam;
  for (sweep = 0; sweep < 100; ++sweep) {
    double off = 0.0, diag = 0.0;
    for (p = 0; p < k; ++p) {
      diag += a[p + k * p] * a[p + k * p];
      for (q = p + 1; q < k; ++q) off += a[p + k * q] * a[p + k * q];
    }
    if (off <= 1e-32 * diag || off == 0.0) break;
    for (p = 0; p < k - 1; ++p) {
      for (q = p + 1; q < k; ++q) {
        double apq = a[p + k * q], theta, t, c, s;
        if (apq == 0.0) continue;
        theta = (a[q + k * q] - a[p + k * p]) / (2.0 * apq);
        t = (theta >= 0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
        c = 1.0 / sqrt(t * t + 1.0);
        s = t * c;
        for (i = 0; i < k; ++i) {          /* columns p, q */
          double x = a[i + k * p], y = a[i + k * q];
          a[i + k * p] = c * x - s * y;
          a[i + k * q] = s * x + c * y;
        }
        for (i = 0; i < k; ++i) {          /* rows p, q */
          double x = a[p + k * i], y = a[q + k * i];
          a[p + k * i] = c * x - s * y;
          a[q + k * i] = s * x + c * y;
        }
      }
    }
  }
  lam = a[0];
  for (p = 1; p < k; ++p) if (a[p + k * p] < lam) lam = a[p + k * p];
  return lam;
}

/* the terms of J: r_k = A_k x - b_k, A_k (m_k x 13, row-major in tA + 65 k), k = l, a, o */
typedef struct {
  double w[3];
  int m[3];                /* 0: absent */
  const double *A[3];
  const double *b[3];
} hsn_terms;

static void hsn_residual(const hsn_terms *t, int k, const double *x, double *r) {
  int i, j;
  for (i = 0; i < t->m[k]; ++i) {
    double s = -t->b[k][i];
    for (j = 0; j < HSN_NX; ++j) s += t->A[k][13 * i + j] * x[j];
    r[i] = s;
  }
}

static double hsn_vnorm(const double *v, int n) {
  double s = 0.0;
  int i;
  for (i = 0; i < n; ++i) s += v[i] * v[i];
  return sqrt(s);
}

static const int HSN_MU0[3] = {21, 26, 31};   /* first multiplier of l, a, o in z */

/* held_set_newton._off_kinks */
static void hsn_off_kinks(const hsn_terms *t, const int *free, const int *active, double *x) {
  int k, i, j;
  for (k = 0; k < 3; ++k) {
    int m = t->m[k], nc = 0, cols[HSN_NX];
    double r[5], d[5], size = k == 0 ? 1e-3 : 1e-2, nd = 0.0, A[5 * HSN_NX], sol[HSN_NX], at[5 * HSN_NX], v[HSN_NX * HSN_NX], sv[HSN_NX];
    if (!free[k] || m == 0) continue;
    hsn_residual(t, k, x, r);
    if (hsn_vnorm(r, m) >= 0.1 * size) continue;
    for (i = 0; i < m; ++i) { d[i] = m > 1 ? 1.0 + i * (-1.5 / (m - 1)) : 1.0; nd += d[i] * d[i]; }
    nd = sqrt(nd);
    for (i = 0; i < m; ++i) d[i] = size * d[i] / nd - r[i];
    for (j = 0; j < HSN_NX; ++j) if (!active[j]) cols[nc++] = j;
    for (j = 0; j < nc; ++j) for (i = 0; i < m; ++i) A[i + m * j] = t->A[k][13 * i + cols[j]];
    hsn_lstsq(m, nc, A, d, sol, at, v, sv);
    for (j = 0; j < nc; ++j) x[cols[j]] += sol[j];
  }
}

/* held_set_newton._least_squares_multipliers */
static void hsn_multipliers(hsn_ctx *c, const hsn_terms *t, const int *free, const double *fmask, double *z,
                            double *out) {
  int k, i, j, nc = 0, cols[HSN_NMU], use[HSN_NMU];
  double r[5], G[HSN_NX * HSN_NMU], g0[HSN_NX], sol[HSN_NMU], at[HSN_NX * HSN_NMU], v[HSN_NMU * HSN_NMU], sv[HSN_NMU];
  for (j = 0; j < HSN_NMU; ++j) use[j] = 1;
  for (k = 0; k < 3; ++k) {
    double n, s;
    int m = t->m[k], s0 = HSN_MU0[k], len = k == 2 ? 4 : 5;
    if (!free[k] || m == 0) continue;
    hsn_residual(t, k, z, r);
    n = hsn_vnorm(r, m);
    s = t->w[k] / (n > 1e-300 ? n : 1e-300);
    if (k == 2) {
      int f, q = 0;
      for (f = 0; f < 4; ++f) z[s0 + f] = 0.0;
      for (f = 0; f < 4; ++f) if (fmask[f] > 0) z[s0 + f] = s * r[q++];
    } else {
      for (i = 0; i < m; ++i) z[s0 + i] = s * r[i];
    }
    for (i = 0; i < len; ++i) use[s0 - 13 + i] = 0;
  }
  hsn_eval(c, z, out);
  /* G = dF_x/d(multipliers): rows 0..12, columns 13..47 of the Jacobian */
  for (j = 0; j < HSN_NMU; ++j) {
    int nz = 0;
    if (!use[j]) continue;
    for (i = 0; i < HSN_NX; ++i) if (out[HSN_NZ * (1 + 13 + j) + i] != 0.0) { nz = 1; break; }
    if (nz) cols[nc++] = j;
  }
  for (i = 0; i < HSN_NX; ++i) {
    double s = out[i];
    for (j = 0; j < nc; ++j) s -= out[HSN_NZ * (1 + 13 + cols[j]) + i] * z[13 + cols[j]];
    g0[i] = -s;
  }
  for (j = 0; j < nc; ++j) for (i = 0; i < HSN_NX; ++i) G[i + HSN_NX * j] = out[HSN_NZ * (1 + 13 + cols[j]) + i];
  hsn_lstsq(HSN_NX, nc, G, g0, sol, at, v, sv);
  for (j = 0; j < nc; ++j) z[13 + cols[j]] = sol[j];
}

/* held_set_newton._hessian + _second_order: 1 and the least reduced eigenvalue in *lam if
 * the Hessian of L is PSD on the null space of the active constraints, else 0 */
static int hsn_second_order(const hsn_terms *t, const int *free, const int *held, const double *fmask,
                            const double *bmask, const double *x, const double *out, double *lam) {
  int i, j, k, q, nr = 0, rows[HSN_NZ], nzs = 0;
  double H[HSN_NX * HSN_NX], C[HSN_NZ * HSN_NX], V[HSN_NZ * HSN_NZ], sv[HSN_NZ], smax = 0.0, cut;
  double Z[HSN_NX * HSN_NX], HZ[HSN_NX * HSN_NX], Hz[HSN_NX * HSN_NX], hmax = 0.0;
  for (j = 0; j < HSN_NX; ++j) for (i = 0; i < HSN_NX; ++i) H[i + HSN_NX * j] = out[HSN_NZ * (1 + j) + i];
  for (k = 0; k < 3; ++k) {
    double r[5], u[5], n, au[HSN_NX];
    int m = t->m[k];
    if (!free[k] || m == 0) continue;
    hsn_residual(t, k, x, r);
    n = hsn_vnorm(r, m);
    for (i = 0; i < m; ++i) u[i] = r[i] / n;
    for (j = 0; j < HSN_NX; ++j) {
      double s = 0.0;
      for (i = 0; i < m; ++i) s += t->A[k][13 * i + j] * u[i];
      au[j] = s;
    }
    for (j = 0; j < HSN_NX; ++j) for (i = 0; i < HSN_NX; ++i) {
      double ata = 0.0;
      for (q = 0; q < m; ++q) ata += t->A[k][13 * q + i] * t->A[k][13 * q + j];
      H[i + HSN_NX * j] += t->w[k] / n * (ata - au[i] * au[j]);
    }
  }
  /* active rows: fixed feet, held terms, active bounds */
  for (i = 0; i < 8; ++i) if (fmask[i / 2] > 0) rows[nr++] = 13 + i;
  for (k = 0; k < 3; ++k) {
    if (!held[k]) continue;
    for (i = 0; i < (k == 2 ? 4 : 5); ++i) if (k != 2 || fmask[i] > 0) rows[nr++] = HSN_MU0[k] + i;
  }
  for (i = 0; i < HSN_NX; ++i) if (bmask[i] > 0) rows[nr++] = 35 + i;
  if (nr > 0) {
    /* null space of C (nr x 13): the complement of its row space.  Jacobi SVD of C^T (nr
     * columns in R^13): the columns with s_j > 1e-10 max(s_max, 1) (numpy's rank rule of
     * _second_order), normalised, span the row space; Gram-Schmidt (twice) of e_1..e_13
     * against them gives an orthonormal basis of the rest. */
    int rank = 0;
    double Q[HSN_NX * HSN_NX];
    for (i = 0; i < nr; ++i) for (j = 0; j < HSN_NX; ++j) C[j + HSN_NX * i] = out[HSN_NZ * (1 + j) + rows[i]];
    hsn_svd(HSN_NX, nr, C, V, sv);
    for (j = 0; j < nr; ++j) if (sv[j] > smax) smax = sv[j];
    cut = 1e-10 * (smax > 1.0 ? smax : 1.0);
    for (j = 0; j < nr && rank < HSN_NX; ++j) {
      if (!(sv[j] > cut)) continue;
      for (i = 0; i < HSN_NX; ++i) Q[i + HSN_NX * rank] = C[i + HSN_NX * j] / sv[j];
      ++rank;
    }
    for (q = 0; q < HSN_NX && rank + nzs < HSN_NX; ++q) {
      double u[HSN_NX], nu;
      int pass, col;
      for (i = 0; i < HSN_NX; ++i) u[i] = i == q ? 1.0 : 0.0;
      for (pass = 0; pass < 2; ++pass) {
        for (col = 0; col < rank + nzs; ++col) {
          const double *b = col < rank ? Q + HSN_NX * col : Z + HSN_NX * (col - rank);
          double d = 0.0;
          for (i = 0; i < HSN_NX; ++i) d += b[i] * u[i];
          for (i = 0; i < HSN_NX; ++i) u[i] -= d * b[i];
        }
      }
      nu = hsn_vnorm(u, HSN_NX);
      /* below 1/sqrt(13) for every e_q only once the basis is complete, so a later e_q serves */
      if (nu < 0.1) continue;
      for (i = 0; i < HSN_NX; ++i) Z[i + HSN_NX * nzs] = u[i] / nu;
      ++nzs;
    }
  } else {
    nzs = HSN_NX;
    for (j = 0; j < HSN_NX * HSN_NX; ++j) Z[j] = 0.0;
    for (j = 0; j < HSN_NX; ++j) Z[j + HSN_NX * j] = 1.0;
  }
  if (nzs == 0) { *lam = 0.0; return 1; }
  for (j = 0; j < nzs; ++j) for (i = 0; i < HSN_NX; ++i) {       /* HZ = sym(H) Z */
    double s = 0.0;
    for (q = 0; q < HSN_NX; ++q) s += 0.5 * (H[i + HSN_NX * q] + H[q + HSN_NX * i]) * Z[q + HSN_NX * j];
    HZ[i + HSN_NX * j] = s;
  }
  for (j = 0; j < nzs; ++j) for (i = 0; i < nzs; ++i) {
    double s = 0.0;
    for (q = 0; q < HSN_NX; ++q) s += Z[q + HSN_NX * i] * HZ[q + HSN_NX * j];
    Hz[i + nzs * j] = s;
    if (fabs(s) > hmax) hmax = fabs(s);
  }
  *lam = hsn_min_eig(nzs, Hz);
  return !(*lam < -1e-8 * (hmax > 1.0 ? hmax : 1.0));
}

/* held_set_newton.solve_held_set.  tw, tm, tA (3 x 5 x 13, row-major per term), tb (3 x 5):
 * the terms (m = 0: absent); held (3, in: guess, out: the certified set), bnd (13, in: hinted
 * active bounds, out: the certified ones; 0 none, 1 lower, 2 upper); dopt = (feas_tol,
 * kkt_tol, bound_tol), iopt = (max_rounds, max_newton); max_evals < 0: no limit.
 * Returns 1 (certified: x, held, bnd, lam set) or 0. */
CASADI_SYMBOL_EXPORT int hsn_solve_held_set(const double *p, const double *fmask, const double *tw, const int *tm,
                                            const double *tA, const double *tbv, const double *x_start,
                                            const double *lbx, const double *ubx, int *held, int *bnd,
                                            const double *dopt, const int *iopt, long long max_evals,
                                            double *x_out, double *lam, long long *calls,
                                            double *work, long long *iwork) {
  hsn_ctx c;
  hsn_terms t;
  double z[HSN_NZ], par[61], out[HSN_OUT], tolk, wmax = 0.0, scale[3], pmax;
  int lower[HSN_NX], upper[HSN_NX], box[HSN_NX], i, k, round, present[3], blk[2];
  long long limit = max_evals < 0 ? -1 : *calls + max_evals;
  double feas_tol = dopt[0], kkt_tol = dopt[1], bound_tol = dopt[2];
  for (k = 0; k < 3; ++k) {
    t.w[k] = tw[k];
    t.m[k] = tm[k];
    t.A[k] = tA + 65 * k;
    t.b[k] = tbv + 5 * k;
    present[k] = tm[k] > 0;
    held[k] = held[k] && present[k];
    if (present[k] && tw[k] > wmax) wmax = tw[k];
  }
  for (i = 0; i < HSN_NZ; ++i) z[i] = 0.0;
  for (i = 0; i < HSN_NX; ++i) {
    double xi = x_start[i], tbi;
    if (xi < lbx[i]) xi = lbx[i];        /* np.clip */
    if (xi > ubx[i]) xi = ubx[i];
    z[i] = xi;
    tbi = bound_tol * (isfinite(lbx[i]) ? (fabs(lbx[i]) > 1.0 ? fabs(lbx[i]) : 1.0) : 1.0);
    lower[i] = z[i] <= lbx[i] + tbi || bnd[i] == 1;
    upper[i] = (z[i] >= ubx[i] - tbi || bnd[i] == 2) && !lower[i];
  }
  tolk = kkt_tol * (1.0 + HSN_DEG * wmax);
  pmax = p[20];
  for (i = 21; i < 25; ++i) if (p[i] > pmax) pmax = p[i];
  scale[0] = 1e-9 * pmax;
  scale[1] = 1e-7;
  scale[2] = 1e-7;
  for (i = 0; i < 25; ++i) par[i] = p[i];
  for (i = 0; i < 4; ++i) par[25 + i] = fmask[i];
  hsn_ctx_init(&c, par, work, iwork, *calls);

  for (round = 0; round < iopt[0]; ++round) {
    int freek[3], active[HSN_NX], changed = 0, st, anyfix = 0;
    for (i = 0; i < HSN_NX; ++i) {
      active[i] = lower[i] || upper[i];
      par[35 + i] = active[i] ? 1.0 : 0.0;
      par[48 + i] = lower[i] ? lbx[i] : (upper[i] ? ubx[i] : 0.0);
      box[i] = !active[i] && i >= 5 && i < 10;
    }
    for (k = 0; k < 3; ++k) {
      freek[k] = present[k] && !held[k];
      par[29 + k] = freek[k] ? 1.0 : 0.0;
      par[32 + k] = held[k] ? 1.0 : 0.0;
    }
    hsn_off_kinks(&t, freek, active, z);
    c.calls = *calls;
    hsn_multipliers(&c, &t, freek, fmask, z, out);
    *calls = c.calls;
    st = hsn_newton(z, par, tolk, iopt[1], lbx, ubx, box, limit, out, calls, blk, work, iwork);
    if (st == 2 || (limit >= 0 && *calls > limit)) return 0;
    if (st == 1) {
      if (blk[1] == 0) lower[blk[0]] = 1; else upper[blk[0]] = 1;
      changed = 1;
    }
    {   /* primal: bounds */
      int any = 0, lo[HSN_NX], up[HSN_NX];
      for (i = 0; i < HSN_NX; ++i) {
        int act = lower[i] || upper[i];
        lo[i] = !act && z[i] < lbx[i] - 1e-12;
        up[i] = !act && !lo[i] && z[i] > ubx[i] + 1e-12;
        any |= lo[i] || up[i];
      }
      if (any) {
        for (i = 0; i < HSN_NX; ++i) { lower[i] |= lo[i]; upper[i] |= up[i]; }
        changed = 1;
      }
    }
    if (!changed) {
      int any = 0, ol[HSN_NX], ou[HSN_NX];
      for (i = 0; i < HSN_NX; ++i) {   /* dual: nu <= 0 at a lower bound, >= 0 at an upper one */
        ol[i] = lower[i] && z[35 + i] > 1e-9;
        ou[i] = upper[i] && z[35 + i] < -1e-9;
        any |= ol[i] || ou[i];
      }
      if (any) {
        for (i = 0; i < HSN_NX; ++i) { lower[i] &= !ol[i]; upper[i] &= !ou[i]; }
        changed = 1;
      }
      for (k = 0; k < 3; ++k) {        /* a free term at its kink is held */
        double r[5];
        if (!freek[k]) continue;
        hsn_residual(&t, k, z, r);
        if (hsn_vnorm(r, t.m[k]) <= scale[k]) { held[k] = 1; changed = 1; }
      }
      for (k = 0; k < 3; ++k) {        /* a held term with ||mu|| > w is released */
        if (!present[k] || !held[k] || freek[k]) continue;
        if (hsn_vnorm(z + HSN_MU0[k], k == 2 ? 4 : 5) > t.w[k] * (1 + 1e-9) + 1e-12) { held[k] = 0; changed = 1; }
      }
    }
    if (changed) {
      for (i = 0; i < HSN_NX; ++i) {
        if (z[i] < lbx[i]) z[i] = lbx[i];
        if (z[i] > ubx[i]) z[i] = ubx[i];
      }
      for (i = 0; i < HSN_NX; ++i) if (!(lower[i] || upper[i])) z[35 + i] = 0.0;
      continue;
    }
    for (k = 0; k < 3; ++k) freek[k] = present[k] && !held[k];
    if (!hsn_second_order(&t, freek, held, fmask, par + 35, z, out, lam)) return 0;
    {
      double ferr = 0.0;
      for (i = 0; i < 4; ++i) anyfix |= fmask[i] > 0;
      if (anyfix) for (i = 13; i < 21; ++i) if (fabs(out[i]) > ferr) ferr = fabs(out[i]);
      if (ferr > feas_tol) return 0;
      for (i = 0; i < HSN_NX; ++i) if (z[i] < lbx[i] || z[i] > ubx[i]) return 0;
    }
    for (i = 0; i < HSN_NX; ++i) { x_out[i] = z[i]; bnd[i] = lower[i] ? 1 : (upper[i] ? 2 : 0); }
    return 1;
  }
  return 0;
}
