/* eomotion runtime: the generators of an eomotion export, in C99.
 *
 * This header is internal to an export: the API is include/eomotion_<gen>.h. It is the same
 * for every generator; the generated src/eomotion_config.h says which generator it is, which
 * precision and which names, and the generated src/eomotion_<gen>_data.c holds its data.
 */
#ifndef EOMOTION_RT_H
#define EOMOTION_RT_H

#include "eomotion_config.h"
#include "types.h" /* DAQP's c_float */

/* eo_real is DAQP's c_float: double, or float with EOMOTION_SINGLE (DAQP_SINGLE_PRECISION) */
typedef c_float eo_real;

#define EO_GEN_PTOS 1
#define EO_GEN_PEOS 2
#define EO_GEN_TOMPC 3
#define EO_GEN_EOMPC 4

/* A PTOS law's constants (Eq. 5-6): k2, J, k1/k2, 2·â·α */
typedef struct {
    eo_real amax, vmax, y_l, k2, jj, slope, root;
} eo_law;

/* Everything the export fixes, in SI units; written by eomotion export (eomotion_<gen>_data.c) */
typedef struct {
    /* every generator */
    eo_real dt;          /* update period [s] */
    eo_real amax, vmax, ymax; /* axis limits [m/s^2], [m/s], [m] */
    eo_real settle_tol;  /* SETTLED tolerance [m], [m/s] */
    /* PTOS and PEOS: the law's shape; MPC: the fallback law's */
    eo_real y_l, xi, alpha;
    /* PEOS */
    eo_real retarget_tol, retime_tol; /* [m], [s] */
    int guard, brake_floor;
    int nt, ny, nv;      /* grid sizes; nv = 0: tables tuned from rest (2-D) */
    const eo_real *t_grid, *y_grid, *v_grid; /* [s], [m], [m/s] */
    const eo_real *a_tab, *v_tab; /* (nt, ny[, nv]) row-major [m/s^2], [m/s] */
    /* TOMPC, EOMPC */
    int n_horizons;      /* horizons of the family, by increasing settling time */
    int n_max;           /* most blocks in a horizon */
    const int *n_blocks; /* (n_horizons) blocks of each horizon */
    const int *offset;   /* (n_horizons) index of each horizon's first block in blocks */
    const short *blocks; /* block lengths [samples], horizon after horizon */
    const int *samples;  /* (n_horizons) settling time of each horizon [samples] */
    eo_real c1, c3;      /* EOMPC's objective: the power model's c1 [kW s^2/m^2], c3 [kW s^4/m^2] */
    eo_real fast_effort; /* weight of the input regularisation of the time-optimal objective */
    eo_real primal_tol;  /* DAQP settings */
    int iter_limit;
    int iter_cap;        /* DAQP iterations a step may spend, over all its QPs (0: no cap) */
    int setup_cap;       /* single precision: QPs a step may condense and set up (0: no cap) */
    /* TOMPC, EOMPC on a model other than the rigid axis (eomotion_model.inc; model_n = 0 on
       the rigid axis): its states, what bounds its time from below (1 the rigid axis' from
       (y, v), 2 the two-mass axis' centre of mass, 0 none) */
    int model_n, model_kind;
    int m_pos, m_vel, m_acc; /* the position of interest, its velocity, the acceleration (-1) */
    int m_kinetic;       /* the c2 term is fixed by the ends (left out) */
    int m_in_samples, m_in_points; /* boxed inside the first samples, at points each */
    int m_n_sub;         /* rows of the boxes inside a step */
    eo_real c2;          /* EOMPC's objective: the power model's c2 */
    eo_real m_umax;      /* the input's limit */
    eo_real m_share;     /* two-mass: the load's share of the mass */
    eo_real m_brake;     /* amax / jmax (0 without a jerk limit) [s] */
    eo_real m_margin;    /* the QPs' narrowing of the boxes */
    /* (K+1, n, n) Ad^s and (K+1, n) the sums of Ad^i Bd over i < s, for s = 0 ... K */
    const eo_real *m_powers, *m_prefix;
    const eo_real *m_in_powers, *m_in_prefix; /* the same at Ts / m_in_points */
    const eo_real *m_rest, *m_glide, *m_box, *m_rate; /* (n): at rest, gliding, box, dy/dt */
    const int *m_boxed, *m_affine, *m_is_pos; /* (n) */
    const eo_real *m_cost; /* (longest block, 3, n+1, n+1) step costs of c1, c2, c3 */
    const eo_real *m_perp; /* (n-1, n) the complement of the rest direction */
    const eo_real *m_sub_x, *m_sub_u, *m_sub_box; /* (n_sub, n), (n_sub), (n_sub) */
    const int *m_sub_pos; /* (n_sub) */
} eo_data;

extern const eo_data EO_DATA_NAME;

#endif
