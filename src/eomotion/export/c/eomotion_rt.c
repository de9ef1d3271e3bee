/* eomotion runtime: PTOS, PEOS, TOMPC and EOMPC of the Python library, in C99.
 *
 * Every function here is a line-by-line port of the Python generator it names (the module and
 * function in brackets). The laws, the limits and Problem B keep the Python's order of
 * floating-point operations (PTOS and PEOS step bit for bit); the QPs are condensed here by the
 * same formulas but their own sums and a Cholesky solve, so a double export's MPC steps agree
 * with the Python's to about 1e-10 (tested to 1e-9), and a status decided at a knife edge can
 * differ (docs/export.md). No recursion; every loop is
 * bounded; the QP solver (DAQP) has its iteration limit set (eo_data.iter_limit).
 *
 * Memory: by default (double) init allocates one DAQP workspace per horizon and objective, as
 * the Python generator holds them, and step never allocates. With EOMOTION_CONDENSE_ON_TARGET
 * (single precision) nothing is allocated at all: one QP at a time is condensed into the
 * state's own arena when Problem B asks for a horizon other than the one it holds.
 */
#include <float.h>
#include <limits.h>
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "eomotion_rt.h"
#include EO_PUBLIC_HEADER
#include "api.h"
#include "utils.h"

#if EOMOTION_CONDENSE_ON_TARGET
#define EO_ALLOC(size) eo_arena_malloc(size)
#define EO_FREE(p) ((void)(p))
#else
#include <stdlib.h>
#define EO_ALLOC(size) malloc(size)
#define EO_FREE(p) free(p)
#endif

#define EO_MAGIC 0x656f6d6fL /* "eomo": an initialised state */
#define EO_IS_MPC (EOMOTION_GENERATOR == EO_GEN_TOMPC || EOMOTION_GENERATOR == EO_GEN_EOMPC)
#define EO_PTOS_FAMILY (EOMOTION_GENERATOR == EO_GEN_PTOS || EOMOTION_GENERATOR == EO_GEN_PEOS)
#define EO_IS_MODEL (EO_IS_MPC && EOMOTION_MODEL) /* an MPC on a model (eomotion_model.inc) */

#define D EO_DATA_NAME

/* QP outcomes (eomotion.generators.qp.QPStatus) */
#define EO_QP_OPTIMAL 0
#define EO_QP_INFEASIBLE 1
#define EO_QP_FAILED 2
#define EO_QP_CAPPED 3 /* the step's iteration cap ran out before an answer */
#define EO_DAQP_ITERLIMIT (-4) /* DAQP's exit flag of a solve out of iterations */
#define EO_NO_CAP 1000000000   /* a step's budget without a cap: never reached */

/* One condensed Problem A (eomotion.generators.qp.CondensedQP) and its DAQP workspace */
typedef struct {
    int n;           /* blocks */
    int ready;       /* set up */
    c_float *H, *f, *A, *bu, *bl, *g, *uc, *x;
    c_float *lam;    /* the multipliers of its last solve (0 where it failed): its own set */
    int n_mutable;   /* ... and how many of its bounds and inequalities were active (-1:
                        its last solve failed, its working set is unknown) */
    int *sense;
    /* a model's QP (eomotion_model.inc): its rows after the n bounds, the box rows among them
       (then the equalities), the rows' limits bu0, which rows box a position, and its
       constraints' keys, sorted, with their indices */
    int rows, n_box, n_pos;
    c_float *bu0;
    int *pos_rows, *order;
    long long *keys_s;
    DAQPProblem qp;
    DAQPWorkspace work;
} eo_qp;

typedef struct {
    long magic;
    eo_real y, v;
    eo_real u;         /* the input held over the last step */
    eo_law law;        /* PTOS/PEOS: the axis limits' law; MPC: the fallback law */
    int step_qps, step_iters, step_setups;
#if EOMOTION_GENERATOR == EO_GEN_PEOS
    double clock, cmd_deadline; /* the generator's own clock [s]: double in either precision
                                   (a float's would stop counting 1 ms steps after hours) */
    int has_command, cmd_has_deadline, guarded;
    eo_real cmd_target;
    eo_law active;
#endif
#if EO_IS_MPC
    int prev_samples;
    long clock;          /* steps taken: the warm start maps by it */
    int budget, capped;  /* the step's iterations left; whether it ran out */
    int resume;          /* where a search up that ran out goes on [samples] (0: none) ... */
    long resume_clock;   /* ... as of that step */
    int has_search;      /* a time-optimal search ran, toward search_target */
    eo_real search_target;
    int has_last, last_family, last_j, last_mutable; /* the last QP solved to its optimum ... */
    long last_clock;     /* ... at that step ... */
    eo_real last_target; /* ... toward that target, and its multipliers */
    c_float last_lam[3 * EOMOTION_N_MAX];
    c_float plan_u[EOMOTION_N_MAX]; /* the inputs of the plan kept this step */
    int has_tail, tail_j, tail_used; /* the applied plan, for a step out of iterations */
    eo_real tail_target;
    c_float tail_u[EOMOTION_N_MAX];
#if EOMOTION_CONDENSE_ON_TARGET
    eo_qp slot;        /* the one QP held: family slot_family (0 fast, 1 energy, 2 a model's
                          approach), horizon slot_j */
    int slot_family, slot_j;
#else
    eo_qp *fast, *energy;
#if EO_IS_MODEL
    eo_qp approach;    /* toward a target no horizon reaches: at rest anywhere at the end */
#endif
#endif
#if EO_IS_MODEL
    eo_real x[EOMOTION_MODEL_N]; /* the model's state */
    eo_real m_u;       /* the model's input held over the last step */
    int last_count;    /* the last optimal solve's constraints: their keys, sorted, and ... */
    long long last_keys[EOMOTION_ROWS_MAX];
    signed char last_flags[EOMOTION_ROWS_MAX]; /* ... their sense bits (equalities: 0) */
#endif
#endif
#if EOMOTION_CONDENSE_ON_TARGET
    size_t arena_top, arena_used;
    int arena_overflow;
    double arena_[(EOMOTION_ARENA_BYTES + sizeof(double) - 1) / sizeof(double) + 1];
#endif
} eo_state;

/* the public state must hold the private one (a negative array size fails the build) */
typedef char eo_state_fits[(sizeof(eo_state) <= EO_STATE_BYTES) ? 1 : -1];

/* -- the arena (no heap) -------------------------------------------------------------------- */

#if EOMOTION_CONDENSE_ON_TARGET
static eo_state *eo_arena_owner = NULL; /* the state whose QP is being set up */

void *eo_arena_malloc(size_t size) {
    eo_state *s = eo_arena_owner;
    size_t start, end;
    if (s == NULL) return NULL;
    start = (s->arena_top + 15u) & ~(size_t)15u;
    end = start + (size == 0 ? 1 : size);
    if (end > (size_t)EOMOTION_ARENA_BYTES || end < start) {
        s->arena_overflow = 1;
        return NULL;
    }
    s->arena_top = end;
    if (end > s->arena_used) s->arena_used = end;
    return (unsigned char *)s->arena_ + start;
}

void *eo_arena_calloc(size_t count, size_t size) {
    void *p;
    if (size != 0 && count > ((size_t)-1) / size) return NULL;
    p = eo_arena_malloc(count * size);
    if (p != NULL) memset(p, 0, count * size);
    return p;
}

void eo_arena_free(void *p) { (void)p; }

#if EO_IS_MPC
/* size bytes past the top, not reserved (the next allocation may take them); NULL if the
   arena cannot hold them */
static c_float *eo_arena_scratch(size_t size) {
    eo_state *s = eo_arena_owner;
    size_t start, end;
    if (s == NULL) return NULL;
    start = (s->arena_top + 15u) & ~(size_t)15u;
    end = start + size;
    if (end > (size_t)EOMOTION_ARENA_BYTES || end < start) {
        s->arena_overflow = 1;
        return NULL;
    }
    if (end > s->arena_used) s->arena_used = end;
    return (c_float *)(void *)((unsigned char *)s->arena_ + start);
}
#endif
#endif

/* -- the PTOS law (eomotion.generators.ptos) ----------------------------------------------- */

static eo_real clip(eo_real x, eo_real lo, eo_real hi) {
    return x < lo ? lo : (x > hi ? hi : x);
}

static eo_real eo_fabs(eo_real x) { return x < 0 ? -x : x; }

static eo_real eo_sqrt(eo_real x) {
#ifdef DAQP_SINGLE_PRECISION
    return sqrtf(x);
#else
    return sqrt(x);
#endif
}

#if !EO_IS_MODEL
static eo_real eo_copysign(eo_real x, eo_real s) {
#ifdef DAQP_SINGLE_PRECISION
    return copysignf(x, s);
#else
    return copysign(x, s);
#endif
}

static eo_real eo_floor(eo_real x) {
#ifdef DAQP_SINGLE_PRECISION
    return floorf(x);
#else
    return floor(x);
#endif
}
#endif /* !EO_IS_MODEL */

/* [ptos.PTOSLaw] constants for limits (amax, vmax) */
static eo_law make_law(eo_real amax, eo_real vmax, eo_real y_l, eo_real xi, eo_real alpha) {
    eo_law w;
    eo_real k1 = (eo_real)2.0 * alpha * xi * xi / y_l;
    w.amax = amax;
    w.vmax = vmax;
    w.y_l = y_l;
    w.k2 = (eo_real)2.0 * xi * xi * eo_sqrt((eo_real)2.0 * alpha / (amax * y_l));
    w.jj = eo_sqrt(amax * alpha * y_l / (eo_real)2.0);
    w.slope = k1 / w.k2;
    w.root = (eo_real)2.0 * amax * alpha;
    return w;
}

#if !EO_IS_MODEL /* (a model's MPC keeps its limits its own way: eomotion_model.inc) */
/* [ptos.ptos_accel] */
static eo_real law_accel(const eo_law *w, eo_real e, eo_real v) {
    eo_real ae = eo_fabs(e), vd;
    if (ae > w->y_l)
        vd = eo_copysign(eo_sqrt(w->root * ae), e) - eo_copysign(w->jj, e);
    else
        vd = w->slope * e;
    vd = clip(vd, -w->vmax, w->vmax);
    return w->amax * clip(w->k2 * (vd - v), (eo_real)-1.0, (eo_real)1.0);
}

/* -- the limits every generator keeps (eomotion.generators.base) ---------------------------- */

/* [base.stop_distance] */
static eo_real stop_distance(eo_real v, eo_real amax, eo_real dt) {
    eo_real s = eo_fabs(v);
    eo_real q = s / (amax * dt);
    eo_real r = q - eo_floor(q);
    return s * s / ((eo_real)2.0 * amax) + amax * dt * dt * (r - r * r) / (eo_real)2.0;
}

/* [base._reach] */
static eo_real reach(eo_real u, eo_real y, eo_real v, eo_real dt, eo_real amax) {
    eo_real v1 = v + u * dt;
    eo_real y1 = y + (v + (eo_real)0.5 * u * dt) * dt;
    eo_real top = y > y1 ? y : y1;
    if (v > 0 && 0 > v1) {
        eo_real apex = y + v * v / ((eo_real)-2.0 * u);
        top = apex > top ? apex : top;
    }
    if (v1 > 0) {
        y1 += stop_distance(v1, amax, dt);
        top = y1 > top ? y1 : top;
    }
    return top;
}

#if EO_IS_MPC
/* [base.stoppable] */
static int stoppable(eo_real y, eo_real v, eo_real dt) {
    eo_real d = stop_distance(v, D.amax, dt), ym = D.ymax;
    return -ym <= y && y <= ym && (v > 0 ? y + d <= ym : y - d >= -ym);
}
#endif

/* [base._largest] with ok(w) = reach(w, y, v, dt, amax) <= top */
static eo_real largest(eo_real lo, eo_real hi, eo_real y, eo_real v, eo_real dt, eo_real top) {
    int i;
    if (!(reach(lo, y, v, dt, D.amax) <= top)) return lo;
    for (i = 0; i < 60; i++) {
        eo_real mid = (eo_real)0.5 * (lo + hi);
        if (mid <= lo || mid >= hi) break;
        if (reach(mid, y, v, dt, D.amax) <= top)
            lo = mid;
        else
            hi = mid;
    }
    return lo;
}

static eo_real max2(eo_real a, eo_real b) { return b > a ? b : a; }

/* [base.admissible_input]: amax, vmax are the law's (<= 0: the axis') */
static eo_real admissible_input(eo_real u, eo_real y, eo_real v, eo_real dt, eo_real amax,
                                eo_real vmax) {
    eo_real a_ax = D.amax, vm = D.vmax, ym = D.ymax, a, lo, hi, s, top;
    a = (amax <= 0 || amax > a_ax) ? a_ax : amax;
    if (vmax > 0 && vmax < vm) vm = vmax;
    lo = (-vm - v) / dt;
    hi = (vm - v) / dt;
    lo = lo < -a ? -a : lo;
    hi = hi > a ? a : hi;
    if (lo > hi) lo = hi = v > 0 ? -a : a;
    u = u < lo ? lo : (u > hi ? hi : u);
    s = (v > 0 ? v : -v) + a_ax * dt;
    if ((y > 0 ? y : -y) + s * dt + s * s / ((eo_real)2.0 * a_ax) + a_ax * dt * dt / (eo_real)8.0
        <= ym)
        return u;
    top = (y <= ym || v > 0) ? ym : y;
    if (reach(u, y, v, dt, a_ax) > top)
        return largest(max2(-a_ax, (-D.vmax - v) / dt), u, y, v, dt, top);
    top = (y >= -ym || v < 0) ? ym : -y;
    if (reach(-u, -y, -v, dt, a_ax) > top)
        return -largest(max2(-a_ax, (-D.vmax + v) / dt), -u, -y, -v, dt, top);
    return u;
}

/* [base.advance] */
static void advance(eo_real *py, eo_real *pv, eo_real u, eo_real dt) {
    eo_real y = *py, v = *pv, ym = D.ymax, vm = D.vmax;
    eo_real y1 = y + (v + (eo_real)0.5 * u * dt) * dt;
    eo_real v1 = v + u * dt;
    if (v1 > vm)
        v1 = vm;
    else if (v1 < -vm)
        v1 = -vm;
#ifdef DAQP_SINGLE_PRECISION
#define EO_ULPS ((eo_real)1e-6)
#else
#define EO_ULPS ((eo_real)1e-12)
#endif
    if (ym < y1 && y1 <= ym * ((eo_real)1.0 + EO_ULPS))
        y1 = ym;
    else if (-ym * ((eo_real)1.0 + EO_ULPS) <= y1 && y1 < -ym)
        y1 = -ym;
    *py = y1;
    *pv = v1;
}

/* At the target and at rest, within tol [m], [m/s] (the Python generators' test). In single
 * precision also within what a float state can resolve: near y a step moves the position by
 * nothing below half an ulp of y, so a velocity under 2 ulp(y)/dt may never bring y nearer,
 * and the state would stay MOVING for ever a few ulps from the target. */
static int settled(eo_real target, eo_real y, eo_real v, eo_real tol, eo_real dt) {
#ifdef DAQP_SINGLE_PRECISION
    eo_real ulp = (eo_fabs(y) > eo_fabs(target) ? eo_fabs(y) : eo_fabs(target)) * FLT_EPSILON;
    eo_real ty = tol > 4 * ulp ? tol : 4 * ulp, tv = tol > 2 * ulp / dt ? tol : 2 * ulp / dt;
    return eo_fabs(target - y) <= ty && eo_fabs(v) <= tv;
#else
    (void)dt;
    return eo_fabs(target - y) <= tol && eo_fabs(v) <= tol;
#endif
}

#endif /* !EO_IS_MODEL */

#if EO_IS_MPC || EOMOTION_GENERATOR == EO_GEN_PEOS
/* [axis.Axis.min_time] under limits (a, vm), v0 within +-vm */
static eo_real rest_to_rest(eo_real d, eo_real a, eo_real vm) {
    if (a * d <= vm * vm) return (eo_real)2.0 * eo_sqrt(d / a);
    return d / vm + vm / a;
}

static eo_real min_time(eo_real a, eo_real vm, eo_real y0, eo_real v0, eo_real target) {
    eo_real d = target - y0, stop, vp, cruise;
    if (d < 0) {
        d = -d;
        v0 = -v0;
    }
    stop = v0 * eo_fabs(v0) / ((eo_real)2.0 * a);
    if (d < stop) return v0 / a + rest_to_rest(stop - d, a, vm);
    vp = eo_sqrt(((eo_real)2.0 * a * d + v0 * v0) / (eo_real)2.0);
    if (vp <= vm) return (vp - v0) / a + vp / a;
    cruise = d - ((eo_real)2.0 * vm * vm - v0 * v0) / ((eo_real)2.0 * a);
    return (vm - v0) / a + vm / a + cruise / vm;
}
#endif

/* -- PTOS and PEOS (eomotion.generators.ptos, .peos) ----------------------------------------- */

#if EO_PTOS_FAMILY
/* [ptos.PTOS._advance] */
static int ptos_advance(eo_state *s, const eo_law *w, eo_real target) {
    eo_real y = s->y, v = s->v, dt = D.dt, tol = D.settle_tol;
    eo_real u = admissible_input(law_accel(w, target - y, v), y, v, dt, w->amax, w->vmax);
    advance(&y, &v, u, dt);
    s->y = y;
    s->v = v;
    s->u = u;
    return settled(target, y, v, tol, dt) ? EOMOTION_SETTLED : EOMOTION_MOVING;
}
#endif

#if EOMOTION_GENERATOR == EO_GEN_PEOS
/* [tables._cell] */
static int cell(const eo_real *grid, int n, eo_real x, eo_real *w) {
    int lo = 0, hi = n;
    if (x <= grid[0]) {
        *w = 0;
        return 0;
    }
    if (x >= grid[n - 1]) {
        *w = 1;
        return n - 2;
    }
    while (lo < hi) { /* bisect_right */
        int mid = (lo + hi) / 2;
        if (x < grid[mid])
            hi = mid;
        else
            lo = mid + 1;
    }
    lo -= 1;
    *w = (x - grid[lo]) / (grid[lo + 1] - grid[lo]);
    return lo;
}

/* [tables.PEOSTables.lookup] */
static void lookup(eo_real t, eo_real d, eo_real v0, eo_real *am, eo_real *vm) {
    eo_real wt, wy, wv;
    int i = cell(D.t_grid, D.nt, t, &wt), j = cell(D.y_grid, D.ny, d, &wy);
    if (D.nv > 0) {
        int m = cell(D.v_grid, D.nv, v0, &wv), k, di, dj;
        for (k = 0; k < 2; k++) {
            const eo_real *tab = k == 0 ? D.a_tab : D.v_tab;
            eo_real acc = 0;
            for (di = 0; di < 2; di++) {
                eo_real fi = di == 0 ? 1 - wt : wt;
                for (dj = 0; dj < 2; dj++) {
                    eo_real fj = dj == 0 ? 1 - wy : wy;
                    const eo_real *row = tab + ((size_t)(i + di) * D.ny + (j + dj)) * D.nv;
                    acc += fi * fj * ((1 - wv) * row[m] + wv * row[m + 1]);
                }
            }
            if (k == 0)
                *am = acc;
            else
                *vm = acc;
        }
    } else {
        const eo_real *a = D.a_tab, *v = D.v_tab;
        int ny = D.ny;
        eo_real w00 = (1 - wt) * (1 - wy), w01 = (1 - wt) * wy, w10 = wt * (1 - wy),
                w11 = wt * wy;
        *am = w00 * a[i * ny + j] + w01 * a[i * ny + j + 1] + w10 * a[(i + 1) * ny + j] +
              w11 * a[(i + 1) * ny + j + 1];
        *vm = w00 * v[i * ny + j] + w01 * v[i * ny + j + 1] + w10 * v[(i + 1) * ny + j] +
              w11 * v[(i + 1) * ny + j + 1];
    }
}

/* [peos.PEOS._late] */
static int late(const eo_state *s, eo_real amax, eo_real vmax, eo_real target, eo_real ttg) {
    eo_real y = s->y, v = s->v, t = 0;
    if (eo_fabs(v) > vmax) {
        t = (eo_fabs(v) - vmax) / amax;
        y += eo_copysign((eo_fabs(v) + vmax) / (eo_real)2.0 * t, v);
        v = eo_copysign(vmax, v);
    }
    return t + min_time(amax, vmax, y, v, target) > ttg;
}

/* [peos.PEOS._lookup] (ttg given; the guard's count as `guarded`) */
static eo_law peos_lookup(const eo_state *s, eo_real target, eo_real ttg, int *guarded) {
    eo_real e = target - s->y, toward = e >= 0 ? s->v : -s->v, amax = 0, vmax = 0;
    lookup(ttg, eo_fabs(e), toward, &amax, &vmax);
    if (D.brake_floor && toward > 0 && D.nv > 0) {
        eo_real room = max2(eo_fabs(e) - D.y_l, (eo_real)1e-9);
        eo_real need = toward * toward / ((eo_real)2.0 * D.alpha * room);
        amax = max2(amax, D.amax < need ? D.amax : need);
    }
    *guarded = 0;
    if (D.guard && late(s, amax, vmax, target, ttg)) {
        *guarded = 1;
        return s->law;
    }
    return make_law(amax, vmax, D.y_l, D.xi, D.alpha);
}

/* [peos.PEOS.step]; has_ttg = 0: no deadline */
static int peos_step(eo_state *s, eo_real target, int has_ttg, eo_real ttg) {
    double deadline = has_ttg ? s->clock + (double)ttg : 0.0;
    int change = !s->has_command || eo_fabs(s->cmd_target - target) > D.retarget_tol;
    if (!change) {
        if (s->cmd_has_deadline != has_ttg)
            change = 1;
        else if (has_ttg && fabs(deadline - s->cmd_deadline) > (double)D.retime_tol &&
                 !(ttg == 0 && s->cmd_deadline <= s->clock))
            change = 1;
    }
    if (change) {
        int guarded = 0;
        s->active = has_ttg ? peos_lookup(s, target, ttg, &guarded) : s->law;
        s->guarded = guarded;
        s->has_command = 1;
        s->cmd_target = target;
        s->cmd_has_deadline = has_ttg;
        s->cmd_deadline = deadline;
    }
    s->clock += (double)D.dt;
    return ptos_advance(s, &s->active, target);
}
#endif

/* -- TOMPC and EOMPC (eomotion.generators.qp, .horizons, .mpc) ------------------------------- */

#if EO_IS_MPC

#if !EO_IS_MODEL
/* The decision u in blocks; block k lasts tau_k; rows k of lv, ly give v_{k+1}, y_{k+1}. */
static void condense_a(const short *b, int n, eo_real ts, c_float *A, c_float *tau,
                       c_float *t_end) {
    int k, i;
    c_float acc = 0;
    for (k = 0; k < n; k++) {
        tau[k] = (c_float)b[k] * ts;
        acc += tau[k];
        t_end[k] = acc;
    }
    for (k = 0; k < n; k++) {
        for (i = 0; i < n; i++) {
            c_float t_start = t_end[i] - tau[i];
            A[k * n + i] = i <= k ? tau[i] : 0;
            A[(n + k) * n + i] =
                i <= k ? tau[i] * (t_end[k] - (t_start + tau[i]) + tau[i] / (c_float)2.0) : 0;
        }
    }
}

/* H (n x n) and F (n x 3) of the objective [qp.CondensedQP.__init__]; energy: c1, c3 */
static void condense_objective(int energy, const c_float *A, const c_float *tau,
                               const c_float *t_end, int n, c_float *H, c_float *F,
                               c_float *tmp) {
    int i, j, k;
    const c_float *ly = A + n * n;
    for (i = 0; i < 3 * n; i++) F[i] = 0;
    if (energy) {
        /* W = (v_0 ... v_n) = v0 + M u, M = [0; lv]; the c1 term is W' S W with S tridiagonal:
           S_kk += tau_k/3, S_{k+1,k+1} += tau_k/3, S_{k,k+1} = S_{k+1,k} = tau_k/6 */
        c_float *sm = tmp; /* S M, (n+1) x n */
        for (k = 0; k <= n; k++) {
            for (j = 0; j < n; j++) {
                /* M[r][j] = tau_j for r >= j + 1 */
                c_float diag = 0, acc = 0;
                if (k < n) diag += tau[k] / (c_float)3.0;
                if (k > 0) diag += tau[k - 1] / (c_float)3.0;
                if (k >= j + 1) acc += diag * tau[j];
                if (k + 1 <= n && k + 1 >= j + 1 && k < n) acc += tau[k] / (c_float)3.0 /
                                                                   (c_float)2.0 * tau[j];
                if (k >= 1 && k - 1 >= j + 1) acc += tau[k - 1] / (c_float)3.0 /
                                                     (c_float)2.0 * tau[j];
                sm[k * n + j] = acc;
            }
        }
        /* H_ij = 2 c1 tau_i sum_{k > i} (S M)_kj: the rows of S M summed from the bottom up,
           in place (row k becomes the sum of rows k ... n), n^2 instead of n^3/2 */
        for (k = n - 1; k >= 1; k--)
            for (j = 0; j < n; j++) sm[k * n + j] += sm[(k + 1) * n + j];
        for (i = 0; i < n; i++)
            for (j = 0; j < n; j++)
                H[i * n + j] = D.c1 * ((c_float)2.0 * (tau[i] * sm[(i + 1) * n + j]));
        for (i = 0; i < n; i++) { /* S summed over its columns */
            c_float acc = 0;
            for (k = i + 1; k <= n; k++) {
                c_float row = 0;
                if (k < n) row += tau[k] / (c_float)3.0 + tau[k] / (c_float)3.0 / (c_float)2.0;
                if (k > 0) row += tau[k - 1] / (c_float)3.0 + tau[k - 1] / (c_float)3.0 /
                                                               (c_float)2.0;
                acc += tau[i] * row;
            }
            F[i * 3 + 2] = D.c1 * ((c_float)2.0 * acc);
        }
        for (i = 0; i < n; i++) {
            for (j = 0; j < i; j++) { /* symmetrised */
                c_float h = (c_float)0.5 * (H[i * n + j] + H[j * n + i]);
                H[i * n + j] = H[j * n + i] = h;
            }
            H[i * n + i] += D.c3 * ((c_float)2.0 * tau[i]);
        }
    } else {
        /* sum_k tau_k (y_k - y_des)^2 + eps sum_k tau_k u_k^2 */
        /* ly is lower triangular (ly_ki = 0 for k < i): H_ij sums k >= max(i, j) only, and
           H is symmetric: the upper triangle, mirrored (n^3/6 instead of n^3) */
        for (i = 0; i < n; i++) {
            c_float s0 = 0, s2 = 0;
            for (j = i; j < n; j++) {
                c_float acc = 0;
                for (k = j; k < n; k++) acc += ly[k * n + i] * tau[k] * ly[k * n + j];
                H[i * n + j] = H[j * n + i] =
                    (c_float)2.0 * (acc + (i == j ? D.fast_effort * tau[i] : 0));
            }
            for (k = i; k < n; k++) {
                s0 += ly[k * n + i] * tau[k];
                s2 += ly[k * n + i] * tau[k] * t_end[k];
            }
            F[i * 3 + 0] = (c_float)-2.0 * s0;
            F[i * 3 + 1] = (c_float)2.0 * s0;
            F[i * 3 + 2] = (c_float)2.0 * s2;
        }
    }
}

#endif /* !EO_IS_MODEL */

/* uc = -H^{-1} F (F: n x cols) by Cholesky (L in tmp, n x n); 0 or -1 (H not positive
   definite) */
static int solve_shift(const c_float *H, const c_float *F, int n, int cols, c_float *uc,
                       c_float *L) {
    int i, j, k, c;
    for (i = 0; i < n; i++) {
        for (j = 0; j <= i; j++) {
            c_float acc = H[i * n + j];
            for (k = 0; k < j; k++) acc -= L[i * n + k] * L[j * n + k];
            if (i == j) {
                if (!(acc > 0)) return -1;
                L[i * n + i] = eo_sqrt(acc);
            } else {
                L[i * n + j] = acc / L[j * n + j];
            }
        }
    }
    for (c = 0; c < cols; c++) {
        for (i = 0; i < n; i++) { /* L z = -F */
            c_float acc = -F[i * cols + c];
            for (k = 0; k < i; k++) acc -= L[i * n + k] * uc[k * cols + c];
            uc[i * cols + c] = acc / L[i * n + i];
        }
        for (i = n - 1; i >= 0; i--) { /* L' uc = z */
            c_float acc = uc[i * cols + c];
            for (k = i + 1; k < n; k++) acc -= L[k * n + i] * uc[k * cols + c];
            uc[i * cols + c] = acc / L[i * n + i];
        }
    }
    return 0;
}

#if !EO_IS_MODEL
/* The limit of row i of [u (n); v rows (n); y rows (n)]: 0 on the rows of the equalities (at
 * rest at the target at the horizon's end) */
static c_float bound(int i, int n) {
    if (i == 2 * n - 1 || i == 3 * n - 1) return 0;
    return i < n ? D.amax : (i < 2 * n ? D.vmax : D.ymax);
}

/* Condense horizon j with the energy (1) or the time-optimal (0) objective into q and set up
 * DAQP as the Python generator does (eomotion.generators.qp._DAQP). shared_a: A of the same
 * horizon already formed (NULL: form it). Returns 0 or a negative code. */
static int qp_setup(eo_qp *q, int j, int energy, c_float *shared_a) {
    int n = D.n_blocks[j], m = 3 * n, i, r, flag;
    const short *b = D.blocks + D.offset[j];
    c_float *tau, *t_end, *tmp, *F;
    c_float setup_time = 0;
    memset(q, 0, sizeof(*q));
    q->n = n;
    q->H = EO_ALLOC(sizeof(c_float) * (size_t)n * n);
    q->f = EO_ALLOC(sizeof(c_float) * (size_t)n);
    q->A = shared_a != NULL ? shared_a : EO_ALLOC(sizeof(c_float) * (size_t)2 * n * n);
    q->bu = EO_ALLOC(sizeof(c_float) * (size_t)m);
    q->bl = EO_ALLOC(sizeof(c_float) * (size_t)m);
    q->g = EO_ALLOC(sizeof(c_float) * (size_t)m * 3);
    q->uc = EO_ALLOC(sizeof(c_float) * (size_t)n * 3);
    q->x = EO_ALLOC(sizeof(c_float) * (size_t)n);
    q->lam = EO_ALLOC(sizeof(c_float) * (size_t)m);
    q->sense = EO_ALLOC(sizeof(int) * (size_t)m);
#if EOMOTION_CONDENSE_ON_TARGET
    /* the temporaries live past the arena's top, unreserved: DAQP's set-up, after them, may
       take that memory again */
    tau = eo_arena_scratch(sizeof(c_float) * (size_t)(n + n + 3 * n + (n + 1) * n));
    t_end = tau != NULL ? tau + n : NULL;
    F = tau != NULL ? tau + 2 * n : NULL;
    tmp = tau != NULL ? tau + 5 * n : NULL;
#else
    tau = EO_ALLOC(sizeof(c_float) * (size_t)n);
    t_end = EO_ALLOC(sizeof(c_float) * (size_t)n);
    F = EO_ALLOC(sizeof(c_float) * (size_t)n * 3);
    tmp = EO_ALLOC(sizeof(c_float) * (size_t)(n + 1) * n);
#endif
    if (!q->H || !q->f || !q->A || !q->bu || !q->bl || !q->g || !q->uc || !q->x ||
        !q->lam || !q->sense || !tau || !t_end || !F || !tmp) {
        flag = -1;
        goto done;
    }
    if (shared_a != NULL) {
        c_float acc = 0;
        for (i = 0; i < n; i++) {
            tau[i] = (c_float)b[i] * D.dt;
            acc += tau[i];
            t_end[i] = acc;
        }
    } else {
        condense_a(b, n, D.dt, q->A, tau, t_end);
    }
    condense_objective(energy, q->A, tau, t_end, n, q->H, F, tmp);
    if (solve_shift(q->H, F, n, 3, q->uc, tmp) < 0) {
        flag = -1;
        goto done;
    }
    /* bounds base + g p over [u~ (n); v rows (n); y rows (n)], p = (y_des, y0, v0) */
    for (i = 0; i < n; i++) q->f[i] = 0;
    for (i = 0; i < m; i++) {
        q->sense[i] = 0;
        q->lam[i] = 0;
        q->g[i * 3 + 0] = q->g[i * 3 + 1] = q->g[i * 3 + 2] = 0;
    }
    q->sense[2 * n - 1] = q->sense[3 * n - 1] = 5; /* equalities */
    q->g[(3 * n - 1) * 3 + 0] = 1;
    for (i = 0; i < n; i++) {
        q->g[(2 * n + i) * 3 + 1] = -1;
        q->g[(n + i) * 3 + 2] = -1;
        q->g[(2 * n + i) * 3 + 2] = -t_end[i];
    }
    for (r = 0; r < m; r++) { /* the variable shift: g -= [uc; A uc] */
        int c;
        for (c = 0; c < 3; c++) {
            c_float s = 0;
            if (r < n) {
                s = q->uc[r * 3 + c];
            } else {
                int k;
                for (k = 0; k < n; k++) s += q->A[(r - n) * n + k] * q->uc[k * 3 + c];
            }
            q->g[r * 3 + c] -= s;
        }
    }
    for (i = 0; i < m; i++) {
        q->bu[i] = bound(i, n);
        q->bl[i] = -q->bu[i];
    }
    q->qp.n = n;
    q->qp.m = m;
    q->qp.ms = n;
    q->qp.H = q->H;
    q->qp.f = q->f;
    q->qp.A = q->A;
    q->qp.bupper = q->bu;
    q->qp.blower = q->bl;
    q->qp.sense = q->sense;
    q->qp.break_points = NULL;
    q->qp.nh = 0;
    q->qp.problem_type = 0;
    allocate_daqp_settings(&q->work);
    if (q->work.settings == NULL) {
        flag = -1;
        goto done;
    }
    q->work.settings->primal_tol = D.primal_tol;
    q->work.settings->iter_limit = D.iter_limit;
    flag = setup_daqp_main(&q->qp, &q->work, &setup_time, 0);
    if (flag < 0) {
        /* DAQP freed its workspace but not the settings given to it (it leaves them to us) */
        EO_FREE(q->work.settings);
        q->work.settings = NULL;
        goto done;
    }
    q->ready = 1;
    flag = 0;
done:
    EO_FREE(tau);
    EO_FREE(t_end);
    EO_FREE(F);
    EO_FREE(tmp);
    return flag;
}

#endif /* !EO_IS_MODEL */

#if EO_IS_MODEL
static int mqp_setup(eo_qp *q, int j, int family, c_float *shared_a);
#define EO_SETUP(q, family, j) mqp_setup((q), (j), (family), NULL)
#else
#define EO_SETUP(q, family, j) qp_setup((q), (j), (family), NULL)
#endif

#if !EOMOTION_CONDENSE_ON_TARGET
static void qp_release(eo_qp *q, int owns_a) {
    if (q->ready) {
        free_daqp_ldp(&q->work);       /* the LDP: M, R^-1, d, the equality reduction */
        free_daqp_workspace(&q->work); /* the rest, its settings too */
    }
    EO_FREE(q->H);
    EO_FREE(q->f);
    if (owns_a) EO_FREE(q->A);
    EO_FREE(q->bu);
    EO_FREE(q->bl);
    EO_FREE(q->g);
    EO_FREE(q->uc);
    EO_FREE(q->x);
    EO_FREE(q->lam);
    EO_FREE(q->sense);
    EO_FREE(q->bu0);
    EO_FREE(q->pos_rows);
    EO_FREE(q->order);
    EO_FREE(q->keys_s);
    memset(q, 0, sizeof(*q));
}
#endif

/* The QP of horizon j (family 1: energy, 0: fast), set up (NULL if that failed) */
static eo_qp *qp_get(eo_state *s, int family, int j) {
#if EOMOTION_CONDENSE_ON_TARGET
    if (!(s->slot.ready && s->slot_family == family && s->slot_j == j)) {
        s->slot.ready = 0; /* the arena is emptied: nothing of the last QP is freed */
        s->step_setups += 1;
        s->arena_top = 0;
        s->arena_overflow = 0;
        eo_arena_owner = s;
        if (EO_SETUP(&s->slot, family, j) < 0 || s->arena_overflow) {
            eo_arena_owner = NULL;
            s->slot.ready = 0;
            s->slot_j = -1;
            return NULL;
        }
        eo_arena_owner = NULL;
        s->slot_family = family;
        s->slot_j = j;
    }
    return &s->slot;
#else
#if EO_IS_MODEL
    eo_qp *q = family == 2 ? &s->approach : (family ? &s->energy[j] : &s->fast[j]);
#else
    eo_qp *q = family ? &s->energy[j] : &s->fast[j];
#endif
    return q->ready ? q : NULL;
#endif
}

#if !EO_IS_MODEL
/* The base sense of horizon j's QP into sense (3n): its two equalities */
static void base_sense(int n, int *sense) {
    int i;
    for (i = 0; i < 3 * n; i++) sense[i] = 0;
    sense[2 * n - 1] = sense[3 * n - 1] = 5;
}

/* [warm.time_optimal_sense]: a working set for horizon j's time-optimal QP from the analytic
   time-optimal motion from (y0, v0) to rest at target */
static void time_optimal_sense(int j, eo_real y0, eo_real v0, eo_real target, int *sense) {
    int n = D.n_blocks[j], k, cruise, up, down;
    const short *b = D.blocks + D.offset[j];
    eo_real amax = D.amax, vmax = D.vmax, d = target - y0, sg, v, arg, peak, top, t1, t2, t3;
    eo_real acc = 0, lo;
    sg = (d - v0 * eo_fabs(v0) / (2 * amax) >= 0) ? 1 : -1; /* the first phase's sign */
    d = sg * d;
    v = sg * v0;
    arg = amax * d + (eo_real)0.5 * v * v;
    peak = eo_sqrt(arg > 0 ? arg : 0);
    cruise = peak > vmax;
    top = cruise ? vmax : peak;
    t1 = (top - v > 0 ? top - v : 0) / amax;
    t2 = 0;
    if (cruise) {
        t2 = (d - (top * top - v * v) / (2 * amax) - top * top / (2 * amax)) / vmax;
        if (t2 < 0) t2 = 0;
    }
    t3 = t1 + t2 + top / amax;
    up = sg > 0 ? 1 : 3;
    down = sg > 0 ? 3 : 1;
    lo = t1 + t2;
    base_sense(n, sense);
    for (k = 0; k < n; k++) {
        eo_real tau = (eo_real)b[k] * D.dt, end, start;
        acc += tau;
        end = acc;
        start = end - tau;
        if ((end < t1 ? end : t1) - (start < t1 ? start : t1) >= (eo_real)0.9 * tau)
            sense[k] = up;
        if (clip(end, lo, t3) - clip(start, lo, t3) >= (eo_real)0.9 * tau) sense[k] = down;
        if (cruise && k < n - 1 && end > t1 + (eo_real)1e-9 && end < t1 + t2 - (eo_real)1e-9)
            sense[n + k] = up;
    }
}

/* [warm.HorizonWarmStart.before]: the last optimal solve's active set (horizon last_j,
   shift steps ago) mapped onto horizon j into sense (3n): each input bound onto the one of
   the block that starts at the same instant, each row onto the row of its kind that ends
   then, the nearest within a sample (of two as near, the earlier); no match: inactive */
static void map_sense(const eo_state *s, int j, int shift, int *sense) {
    int n = D.n_blocks[j], no = D.n_blocks[s->last_j], k, g;
    const short *b = D.blocks + D.offset[j], *bo = D.blocks + D.offset[s->last_j];
    int t_new[EOMOTION_N_MAX], t_old[EOMOTION_N_MAX], pick[EOMOTION_N_MAX];
    for (g = 0; g < 2; g++) { /* the blocks' starts (inputs), then their ends (v and y rows) */
        int acc = 0, l = 0;
        for (k = 0; k < n; k++) {
            acc += b[k];
            t_new[k] = (g == 0 ? acc - b[k] : acc) + shift;
        }
        acc = 0;
        for (k = 0; k < no; k++) {
            acc += bo[k];
            t_old[k] = g == 0 ? acc - bo[k] : acc;
        }
        for (k = 0; k < n; k++) {
            int t = t_new[k], best, dist;
            while (l + 1 < no && t_old[l + 1] <= t) l++;
            best = l;
            if (t_old[l] < t && l + 1 < no && t_old[l + 1] - t < t - t_old[l]) best = l + 1;
            dist = t_old[best] > t ? t_old[best] - t : t - t_old[best];
            pick[k] = dist > 1 ? -1 : best;
        }
        for (k = 0; k < n; k++) { /* g 0: the inputs; g 1: the v rows and the y rows */
            int r;
            for (r = (g == 0 ? 0 : 1); r <= (g == 0 ? 0 : 2); r++) {
                /* (the old QP's equalities, its end at rest, map onto nothing) */
                c_float lam = pick[k] < 0 || (r > 0 && pick[k] == no - 1)
                                  ? 0 : s->last_lam[r * no + pick[k]];
                sense[r * n + k] = lam > 0 ? 1 : (lam < 0 ? 3 : 0);
            }
        }
    }
    sense[2 * n - 1] = sense[3 * n - 1] = 5;
}

/* the mutable constraints active in multipliers lam of an n-block QP (its equalities left out) */
static int mutable_active(const c_float *lam, int n) {
    int i, count = 0;
    for (i = 0; i < 3 * n; i++)
        if (lam[i] != 0 && i != 2 * n - 1 && i != 3 * n - 1) count++;
    return count;
}

/* [two_layer._TwoLayerMPC._solve, qp.CondensedQP.solve]: u (n) from (y0, v0) to target with
   what is left of the step's iterations, warm-started from the last optimal solve (mapped
   onto this QP), the analytic time-optimal motion (a time-optimal QP without one toward this
   target) or no active bound; stroke > ymax widens the stroke */
static int qp_solve(eo_state *s, int family, int j, eo_real y0, eo_real v0, eo_real target,
                    eo_real stroke, const c_float **u) {
    eo_qp *q;
    DAQPResult res;
    int n, m, i, flag, mask = DAQP_UPDATE_d;
    s->step_qps += 1;
    if (s->budget <= 0) {
        s->capped = 1;
        return EO_QP_CAPPED;
    }
#if EOMOTION_CONDENSE_ON_TARGET
    if (D.setup_cap > 0 && s->step_setups >= D.setup_cap &&
        !(s->slot.ready && s->slot_family == family && s->slot_j == j)) {
        s->capped = 1; /* out of set-ups: as out of iterations */
        return EO_QP_CAPPED;
    }
#endif
    q = qp_get(s, family, j);
    if (q == NULL) return EO_QP_FAILED;
    n = q->n;
    m = 3 * n;
    for (i = 0; i < m; i++) {
        const c_float *g = q->g + i * 3;
        c_float shift = g[0] * target + g[1] * y0 + g[2] * v0, b = bound(i, n);
        q->bl[i] = -b + shift;
        q->bu[i] = b + shift;
    }
    if (stroke > D.ymax) {
        c_float extra = stroke - D.ymax;
        for (i = 2 * n; i < 3 * n - 1; i++) {
            q->bu[i] += extra;
            q->bl[i] -= extra;
        }
    }
    if (family == 0 && !(s->has_last && s->last_target == target)) {
        time_optimal_sense(j, y0, v0, target, q->sense);
        mask |= DAQP_UPDATE_sense;
    } else if (!s->has_last) {
        base_sense(n, q->sense);
        mask |= DAQP_UPDATE_sense;
    } else if (!(s->last_family == family && s->last_j == j && s->last_clock == s->clock) &&
               (s->last_mutable > 0 || q->n_mutable != 0)) {
        /* (neither with an active bound: the map is the QP's own set, its equalities) */
        long shift = s->clock - s->last_clock;
        map_sense(s, j, shift < INT_MAX / 4 ? (int)shift : INT_MAX / 4, q->sense);
        /* unless it is the QP's own last set, which DAQP keeps factorised (none known after
           a solve that failed) */
        for (i = 0; i < m && q->n_mutable >= 0; i++) {
            int own = (i == 2 * n - 1 || i == 3 * n - 1)
                          ? 5 : (q->lam[i] > 0 ? 1 : (q->lam[i] < 0 ? 3 : 0));
            if (own != q->sense[i]) break;
        }
        if (q->n_mutable < 0 || i < m) mask |= DAQP_UPDATE_sense;
    }
    q->qp.bupper = q->bu;
    q->qp.blower = q->bl;
    q->work.settings->iter_limit = s->budget < D.iter_limit ? s->budget : D.iter_limit;
    flag = daqp_update_ldp(mask, &q->work, &q->qp);
    if (flag < 0) return EO_QP_FAILED;
    memset(&res, 0, sizeof(res));
    res.x = q->x;
    res.lam = q->lam;
    daqp_solve(&res, &q->work);
    /* (DAQP leaves the multipliers as they were where a solve fails: its own set unknown) */
    q->n_mutable = res.exitflag > 0 ? mutable_active(q->lam, n) : -1;
    s->step_iters += res.iter;
    s->budget -= res.iter;
    for (i = 0; i < n; i++) {
        const c_float *c = q->uc + i * 3;
        q->x[i] += c[0] * target + c[1] * y0 + c[2] * v0;
    }
    *u = q->x;
    if (res.exitflag == 1) {
        memcpy(s->last_lam, q->lam, sizeof(c_float) * (size_t)m);
        s->last_mutable = q->n_mutable;
        s->has_last = 1;
        s->last_family = family;
        s->last_j = j;
        s->last_clock = s->clock;
        s->last_target = target;
        return EO_QP_OPTIMAL;
    }
    if (res.exitflag == -1) return EO_QP_INFEASIBLE;
    if (res.exitflag == EO_DAQP_ITERLIMIT) {
        s->capped = 1;
        s->has_last = 0; /* (its working set is no plan's) */
        return EO_QP_CAPPED;
    }
    return EO_QP_FAILED;
}

#endif /* !EO_IS_MODEL */

/* keep the n inputs of a plan found this step (a later solve may reuse the QP's buffer) */
static void keep_plan(eo_state *s, int j, const c_float *u) {
    memcpy(s->plan_u, u, sizeof(c_float) * (size_t)D.n_blocks[j]);
}

/* [horizons._Family.first_at_least]: first j with samples[j] >= k (n_horizons if none) */
static int first_at_least(int k) {
    int lo = 0, hi = D.n_horizons;
    while (lo < hi) {
        int mid = (lo + hi) / 2;
        if (D.samples[mid] < k)
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo;
}

/* [horizons._Family.last_at_most]: last j with samples[j] <= k (-1 if none) */
static int last_at_most(int k) {
    int lo = 0, hi = D.n_horizons;
    while (lo < hi) {
        int mid = (lo + hi) / 2;
        if (k < D.samples[mid])
            hi = mid;
        else
            lo = mid + 1;
    }
    return lo - 1;
}

/* the margin of a time's count of samples: 1e-9 as the Python generator's in double, a float's
   resolution at a few hundred samples in single */
#ifdef DAQP_SINGLE_PRECISION
#define EO_SAMPLE_EPS ((eo_real)1e-4)
#else
#define EO_SAMPLE_EPS 1e-9
#endif

/* [steps.K_LB_SLACK]: what the time-optimal time may exceed a whole number of samples by
   and still bound the horizon below by it (a float's resolution in single precision) */
#ifdef DAQP_SINGLE_PRECISION
#define EO_K_LB_SLACK ((eo_real)1e-4)
#else
#define EO_K_LB_SLACK 1e-6
#endif

/* a whole number of samples from a time, clamped to the int range: ceil or floor */
static int to_samples(eo_real x, int up) {
    eo_real r;
    if (!(x < (eo_real)(INT_MAX / 2))) return INT_MAX / 2;
    if (!(x > (eo_real)(-(INT_MAX / 2)))) return -(INT_MAX / 2);
#ifdef DAQP_SINGLE_PRECISION
    r = up ? ceilf(x) : floorf(x);
#else
    r = up ? ceil(x) : floor(x);
#endif
    return (int)r;
}

/* Problem B's outcome [horizons.Plan]: status, samples, the first input (has_u) */
typedef struct {
    int status, samples, has_u;
    eo_real u0;
    int j; /* its horizon (has_u) */
} eo_plan;

#if EO_IS_MODEL
#include "eomotion_model.inc"
/* one QP of the step from the state st (the model's x) */
#define EO_SOLVE(s, family, j, st, target, stroke, u) \
    mqp_solve((s), (family), (j), (st), (target), (stroke), (u))
#else
/* one QP of the step from the state st = (y, v) */
#define EO_SOLVE(s, family, j, st, target, stroke, u) \
    qp_solve((s), (family), (j), (st)[0], (st)[1], (target), (stroke), (u))
#endif

/* [mpc._TwoLayerMPC._fastest] */
static eo_plan fastest(eo_state *s, const eo_real *st, eo_real target, int k_lb, int status,
                       eo_real stroke) {
    eo_plan p = {EOMOTION_FALLBACK, 0, 0, 0, 0};
    int last = D.n_horizons - 1, j_lb = first_at_least(k_lb), j, result, start;
    const c_float *u = NULL, *u2 = NULL;
    if (j_lb > last) return p;
    /* from the last settling time - 1; toward a new target from the bound */
    j = last_at_most(s->prev_samples - 1);
    j = j_lb > j ? j_lb : j;
    if (!(s->has_search && s->search_target == target)) {
        j = j_lb;
        s->resume = 0;
    }
    s->has_search = 1;
    s->search_target = target;
    if (s->resume) { /* a search up ran out of iterations there, steps ago */
        long left = (long)s->resume - (s->clock - s->resume_clock);
        s->resume = 0;
        if (left > 0) {
            int r = first_at_least((int)left);
            r = r < last ? r : last;
            j = r > j ? r : j;
        }
    }
    start = j;
    result = EO_SOLVE(s, 0, j, st, target, stroke, &u);
    if (result == EO_QP_OPTIMAL) {
        eo_real keep = u[0];
        keep_plan(s, j, u);
        while (j > j_lb) { /* (out of iterations: the shortest horizon found so far) */
            int r2 = EO_SOLVE(s, 0, j - 1, st, target, stroke, &u2);
            if (r2 != EO_QP_OPTIMAL) break;
            j -= 1;
            keep = u2[0];
            keep_plan(s, j, u2);
        }
        p.u0 = keep;
    } else {
#if EO_IS_MODEL
        if (j < last && result != EO_QP_CAPPED) {
            /* a model's k_lb is the rigid bound only: when the longest horizon cannot reach
               the target, none can (the approach takes over) */
            int r_last = EO_SOLVE(s, 0, last, st, target, stroke, &u2);
            if (r_last == EO_QP_INFEASIBLE || r_last == EO_QP_CAPPED) return p;
        }
#endif
        while (result != EO_QP_OPTIMAL && result != EO_QP_CAPPED && j < last) {
            j += 1;
            result = EO_SOLVE(s, 0, j, st, target, stroke, &u);
        }
        if (result == EO_QP_CAPPED && j > start) {
            s->resume = D.samples[j];
            s->resume_clock = s->clock;
        }
        if (result != EO_QP_OPTIMAL) return p;
        p.u0 = u[0];
        keep_plan(s, j, u);
    }
    p.status = status;
    p.samples = D.samples[j];
    p.has_u = 1;
    p.j = j;
    return p;
}

/* [mpc._TwoLayerMPC._plan] (has_ttg = 0: no deadline) */
static eo_plan plan_b(eo_state *s, const eo_real *st, eo_real target, int has_ttg,
                      eo_real ttg, int k_lb) {
#if EOMOTION_GENERATOR == EO_GEN_EOMPC
    if (has_ttg) {
        int k_star = to_samples(ttg / D.dt + EO_SAMPLE_EPS, 0);
        if (k_star >= k_lb) {
            int j = last_at_most(k_star);
            j = j < D.n_horizons - 1 ? j : D.n_horizons - 1;
            if (j >= first_at_least(k_lb)) {
                const c_float *u = NULL;
                int status = EO_SOLVE(s, 1, j, st, target, 0, &u);
                if (status == EO_QP_OPTIMAL) {
                    eo_plan p = {EOMOTION_MOVING, D.samples[j], 1, u[0], j};
                    s->resume = 0;
                    keep_plan(s, j, u);
                    return p;
                }
                if (status == EO_QP_CAPPED) {
                    eo_plan p = {EOMOTION_FALLBACK, 0, 0, 0, 0};
                    return p;
                }
                if (status == EO_QP_FAILED) {
                    eo_plan p = fastest(s, st, target, k_lb, EOMOTION_FALLBACK, 0);
                    p.status = EOMOTION_FALLBACK;
                    return p;
                }
                k_lb = k_lb > D.samples[j] + 1 ? k_lb : D.samples[j] + 1;
                return fastest(s, st, target, k_lb, EOMOTION_LATE, 0);
            }
        }
        return fastest(s, st, target, k_lb, EOMOTION_LATE, 0);
    }
#else
    (void)has_ttg;
    (void)ttg;
#endif
    return fastest(s, st, target, k_lb, EOMOTION_MOVING, 0);
}

#if !EO_IS_MODEL
/* [mpc._TwoLayerMPC.step_plan] on the rigid axis */
static int mpc_step(eo_state *s, eo_real target, int has_ttg, eo_real ttg) {
    eo_real y = s->y, v = s->v, ts = D.dt, ym = D.ymax, tol = D.settle_tol, u = 0;
    eo_real st[2];
    eo_plan p;
    int status;
    st[0] = y;
    st[1] = v;
    s->budget = D.iter_cap > 0 ? D.iter_cap : EO_NO_CAP;
    s->capped = 0;
    if (eo_fabs(y) > ym && y * v <= 0) {
        int k_lb = to_samples(min_time(D.amax, D.vmax, y, v, target) / ts - EO_K_LB_SLACK, 1);
        p = fastest(s, st, target, k_lb, EOMOTION_FALLBACK, eo_fabs(y));
    } else if (!stoppable(y, v, ts)) {
        eo_plan brake = {EOMOTION_FALLBACK, 0, 0, 0, 0};
        p = brake;
    } else if (settled(target, y, v, tol, ts)) { /* [mpc.plan] */
        eo_plan settled = {EOMOTION_SETTLED, 0, 0, 0, 0};
        p = settled;
    } else {
        eo_real vm = D.vmax, vc = v > vm ? vm : (v < -vm ? -vm : v);
        int k_lb = to_samples(min_time(D.amax, D.vmax, y, vc, target) / ts - EO_K_LB_SLACK, 1);
        p = plan_b(s, st, target, has_ttg, ttg, k_lb);
    }
    s->clock += 1;
    if (p.status == EOMOTION_SETTLED) {
        s->has_tail = 0;
        u = admissible_input(-v / ts, y, v, ts, 0, 0);
        advance(&y, &v, u, ts);
        if (eo_fabs(v) <= (eo_real)1e-15) v = 0;
        s->y = y;
        s->v = v;
        s->u = u;
        return EOMOTION_SETTLED;
    }
    if (p.has_u) { /* [steps.RigidStep.follow] */
        u = p.u0;
        s->prev_samples = p.samples;
        memcpy(s->tail_u, s->plan_u, sizeof(c_float) * (size_t)D.n_blocks[p.j]);
        s->has_tail = 1;
        s->tail_j = p.j;
        s->tail_used = 1;
        s->tail_target = target;
    } else { /* [steps.RigidStep.fallback] */
        int found = 0;
        if (s->capped && s->has_tail && s->tail_target == target) {
            const short *b = D.blocks + D.offset[s->tail_j];
            int k = 0, i;
            for (i = 0; i < D.n_blocks[s->tail_j]; i++) { /* the block of sample tail_used */
                k += b[i];
                if (s->tail_used < k) {
                    s->tail_used += 1;
                    u = s->tail_u[i];
                    found = 1;
                    break;
                }
            }
        }
        if (!found) {
            s->has_tail = 0;
            s->prev_samples = 0;
            u = law_accel(&s->law, target - y, v);
        }
    }
    u = admissible_input(u, y, v, ts, 0, 0);
    advance(&y, &v, u, ts);
    s->y = y;
    s->v = v;
    s->u = u;
    status = p.status;
    if (settled(target, y, v, tol, ts)) status = EOMOTION_SETTLED;
    return status;
}
#endif /* !EO_IS_MODEL */
#endif /* EO_IS_MPC */

/* -- the API --------------------------------------------------------------------------------- */

static eo_state *state_of(EO_STATE_TYPE *g) { return (eo_state *)(void *)g->opaque_.bytes_; }

static const eo_state *cstate_of(const EO_STATE_TYPE *g) {
    return (const eo_state *)(const void *)g->opaque_.bytes_;
}

static int is_nan(eo_real x) { return isnan(x); }

void EO_NAME(free)(EO_STATE_TYPE *g) {
    eo_state *s;
    if (g == NULL) return;
    s = state_of(g);
    if (s->magic != EO_MAGIC) return;
#if EO_IS_MPC && !EOMOTION_CONDENSE_ON_TARGET
    if (s->fast != NULL || s->energy != NULL) {
        int j;
        for (j = 0; j < D.n_horizons; j++) {
            if (s->energy != NULL) qp_release(&s->energy[j], 0); /* (fast[j]'s rows) */
            if (s->fast != NULL) qp_release(&s->fast[j], 1);
        }
        EO_FREE(s->fast);
        EO_FREE(s->energy);
    }
#if EO_IS_MODEL
    qp_release(&s->approach, 1);
#endif
#endif
    memset(s, 0, sizeof(*s));
}

int EO_NAME(init)(EO_STATE_TYPE *g) {
    eo_state *s;
    if (g == NULL) return EOMOTION_ERR_ARGUMENT;
    s = state_of(g);
    memset(s, 0, sizeof(*s));
    s->magic = EO_MAGIC;
    s->law = make_law(D.amax, D.vmax, D.y_l, D.xi, D.alpha);
#if EOMOTION_GENERATOR == EO_GEN_PEOS
    s->active = s->law;
#endif
#if EO_IS_MPC
#if EOMOTION_CONDENSE_ON_TARGET
    {
        /* the largest QP once: the arena holds it, so it holds every other one */
        int j, widest = 0;
        s->slot_j = -1;
        for (j = 0; j < D.n_horizons; j++)
            if (D.n_blocks[j] > D.n_blocks[widest]) widest = j;
        if (EO_IS_MODEL) widest = D.n_horizons - 1; /* a model's: the most rows */
        if (qp_get(s, EOMOTION_GENERATOR == EO_GEN_EOMPC, widest) == NULL) {
            s->magic = 0;
            return EOMOTION_ERR_INIT;
        }
    }
#else
    {
        int j;
        s->fast = EO_ALLOC(sizeof(eo_qp) * (size_t)D.n_horizons);
        if (s->fast != NULL) memset(s->fast, 0, sizeof(eo_qp) * (size_t)D.n_horizons);
#if EOMOTION_GENERATOR == EO_GEN_EOMPC
        s->energy = EO_ALLOC(sizeof(eo_qp) * (size_t)D.n_horizons);
        if (s->energy != NULL) memset(s->energy, 0, sizeof(eo_qp) * (size_t)D.n_horizons);
#endif
        if (s->fast == NULL || (EOMOTION_GENERATOR == EO_GEN_EOMPC && s->energy == NULL)) {
            EO_NAME(free)(g);
            return EOMOTION_ERR_INIT;
        }
        for (j = 0; j < D.n_horizons; j++) {
#if EO_IS_MODEL
            if (mqp_setup(&s->fast[j], j, 0, NULL) < 0 ||
                (s->energy != NULL && mqp_setup(&s->energy[j], j, 1, s->fast[j].A) < 0)) {
#else
            if (qp_setup(&s->fast[j], j, 0, NULL) < 0 ||
                (s->energy != NULL && qp_setup(&s->energy[j], j, 1, s->fast[j].A) < 0)) {
#endif
                EO_NAME(free)(g);
                return EOMOTION_ERR_INIT;
            }
        }
#if EO_IS_MODEL
        if (mqp_setup(&s->approach, D.n_horizons - 1, 2, NULL) < 0) {
            EO_NAME(free)(g);
            return EOMOTION_ERR_INIT;
        }
#endif
    }
#endif
#endif
    return 0;
}

int EO_NAME(reset)(EO_STATE_TYPE *g, eo_real y, eo_real v) {
    eo_state *s;
    if (g == NULL) return EOMOTION_ERR_ARGUMENT;
    s = state_of(g);
    if (s->magic != EO_MAGIC) return EOMOTION_ERR_INIT;
    if (is_nan(y) || is_nan(v) || y < -D.ymax || y > D.ymax || v < -D.vmax || v > D.vmax)
        return EOMOTION_ERR_ARGUMENT;
    s->y = y;
    s->v = v;
#if EOMOTION_GENERATOR == EO_GEN_PEOS
    s->clock = 0;
    s->has_command = 0;
    s->guarded = 0;
#endif
#if EO_IS_MPC
    s->prev_samples = 0;
    s->has_last = 0;
    s->has_tail = 0;
    s->resume = 0;
#endif
#if EO_IS_MODEL
    { /* [AxisModel.state]: gliding at v through y */
        int i;
        for (i = 0; i < EOMOTION_MODEL_N; i++) s->x[i] = y * D.m_rest[i] + v * D.m_glide[i];
        s->m_u = 0;
    }
#endif
    return 0;
}

int EO_NAME(step)(EO_STATE_TYPE *g, eo_real target, eo_real time_to_go, EO_SETPOINT *sp) {
    eo_state *s;
    int status, has_ttg;
    if (g == NULL || sp == NULL) return EOMOTION_ERR_ARGUMENT;
    s = state_of(g);
    if (s->magic != EO_MAGIC) return EOMOTION_ERR_INIT;
    if (is_nan(target) || target < -D.ymax || target > D.ymax || is_nan(time_to_go) ||
        time_to_go < 0)
        return EOMOTION_ERR_ARGUMENT;
    has_ttg = !isinf(time_to_go); /* +infinity: no deadline */
    s->step_qps = s->step_iters = s->step_setups = 0;
#if EOMOTION_GENERATOR == EO_GEN_PTOS
    (void)has_ttg;
    status = ptos_advance(s, &s->law, target);
#elif EOMOTION_GENERATOR == EO_GEN_PEOS
    status = peos_step(s, target, has_ttg, time_to_go);
#elif EO_IS_MODEL
    status = model_step(s, target, has_ttg, time_to_go);
#else
    status = mpc_step(s, target, has_ttg, time_to_go);
#endif
    sp->y = s->y;
    sp->v = s->v;
    sp->a = s->u;
    sp->status = status;
    sp->qps = s->step_qps;
    sp->iterations = s->step_iters;
    sp->setups = s->step_setups;
    return status;
}

size_t EO_NAME(state_size)(void) { return sizeof(EO_STATE_TYPE); }

int EO_NAME(get_state)(const EO_STATE_TYPE *g, eo_real *x, int n, eo_real *u) {
    const eo_state *s;
    int i, count;
    if (g == NULL || n < 0 || (n > 0 && x == NULL)) return EOMOTION_ERR_ARGUMENT;
    s = cstate_of(g);
    if (s->magic != EO_MAGIC) return EOMOTION_ERR_INIT;
#if EO_IS_MODEL
    count = EOMOTION_MODEL_N;
    for (i = 0; i < n && i < count; i++) x[i] = s->x[i];
    if (u != NULL) *u = s->m_u;
#else
    count = 2;
    for (i = 0; i < n && i < count; i++) x[i] = i == 0 ? s->y : s->v;
    if (u != NULL) *u = s->u;
#endif
    return count;
}

int EO_NAME(get_info)(const EO_STATE_TYPE *g, EO_INFO *info) {
    const eo_state *s;
    if (g == NULL || info == NULL) return EOMOTION_ERR_ARGUMENT;
    s = cstate_of(g);
    if (s->magic != EO_MAGIC) return EOMOTION_ERR_INIT;
    info->dt = D.dt;
    info->amax = D.amax;
    info->vmax = D.vmax;
    info->ymax = D.ymax;
    info->precision = (int)(8 * sizeof(eo_real));
    info->iter_limit = EO_IS_MPC ? D.iter_limit : 0;
    info->iteration_cap = EO_IS_MPC ? D.iter_cap : 0;
    info->setup_cap = EO_IS_MPC ? D.setup_cap : 0;
    info->n_horizons = EO_IS_MPC ? D.n_horizons : 0;
#if EOMOTION_CONDENSE_ON_TARGET
    info->heap = 0;
    info->arena_bytes = EOMOTION_ARENA_BYTES;
    info->arena_used = s->arena_used;
#else
    info->heap = EO_IS_MPC ? 1 : 0;
    info->arena_bytes = 0;
    info->arena_used = 0;
#endif
    return 0;
}
