/* eomotion runtime: TOMPC and EOMPC on an axis model other than the rigid one (the
 * jerk-limited axis, the two-mass axis, a user's model), included by eomotion_rt.c when the
 * export is of such a model (EOMOTION_MODEL).
 *
 * Line-by-line ports of eomotion.generators.mpc.model_qp.ModelQP (Problem A condensed from the
 * model's sample maps, its boxes at every sample and between the first samples, at rest at the
 * end or, for the approach, anywhere inside the stroke), eomotion.generators.mpc.warm
 * (the last optimal solve's active set mapped onto the next QP by each constraint's kind and
 * time) and eomotion.generators.mpc.steps.ModelStep (its fallbacks, every box kept between the
 * samples of the applied step). The model's numbers (its sample maps' powers and prefix sums,
 * its boxes, the step costs of its power model) are the Python generator's own, written by the
 * export; the QPs are condensed here from them by the same formulas.
 *
 * Every loop is bounded; no recursion.
 */

#define EO_MN EOMOTION_MODEL_N /* the model's states */
#define EO_MP (EO_MN + 1)      /* a QP's parameter p = (target, x) */
#define EO_KIND_SPAN 1000000000LL /* [warm._KIND] a kind's span in a constraint's key */
#define EO_MATCH 1500LL        /* [warm.MATCH_SAMPLES] in thousandths of a sample */
#define EO_APPROACH 2          /* the family of the approach QP (0 fast, 1 energy) */

#ifdef DAQP_SINGLE_PRECISION
#define EO_MODEL_EPS ((eo_real)1e-4)
#else
#define EO_MODEL_EPS 1e-9
#endif

/* sample s's state map column of block col: x_s = powers[s] x0 + sum_col gam(s, col) u_col, as
   [AxisModel.sample_maps]: a difference of the prefix sums of Ad^i Bd */
static void gam_col(const c_float *prefix, const int *start, const short *b, int s, int col,
                    c_float *out) {
    int hi = s - start[col], lo, i;
    int end = start[col] + b[col];
    if (hi < 0) hi = 0;
    lo = s - (end < s ? end : s);
    if (hi == 0) lo = 0;
    for (i = 0; i < EO_MN; i++) out[i] = prefix[hi * EO_MN + i] - prefix[lo * EO_MN + i];
}

/* a constraint's key [warm.constraint_keys]: kind * 1e9 + time in thousandths of a sample */
static long long key_of(int kind, long long time) { return (long long)kind * EO_KIND_SPAN + time; }

/* sort keys ascending into keys_s with their constraint indices in order (a shell sort: the
   keys are unique, so the order is the one sort of numpy's stable argsort) */
static void sort_keys(const long long *keys, int count, long long *keys_s, int *order) {
    int gap, i, j;
    for (i = 0; i < count; i++) {
        keys_s[i] = keys[i];
        order[i] = i;
    }
    for (gap = count / 2; gap > 0; gap /= 2) {
        for (i = gap; i < count; i++) {
            long long k = keys_s[i];
            int o = order[i];
            for (j = i; j >= gap && keys_s[j - gap] > k; j -= gap) {
                keys_s[j] = keys_s[j - gap];
                order[j] = order[j - gap];
            }
            keys_s[j] = k;
            order[j] = o;
        }
    }
}

/* [model_qp.ModelQP.__init__]: horizon j of family 0 (time-optimal), 1 (energy) or
   EO_APPROACH (time-optimal, at rest anywhere inside the stroke: horizon j is the longest);
   shared_a: the rows of the same horizon and end already formed (the other objective's QP
   of horizon j: its constraints are these), or NULL */
static int mqp_setup(eo_qp *q, int j, int family, c_float *shared_a) {
    int m = D.n_blocks[j], K = D.samples[j], n = EO_MN;
    int free_end = family == EO_APPROACH, energy = family == 1;
    const short *b = D.blocks + D.offset[j];
    const c_float *pw = D.m_powers, *pf = D.m_prefix;
    int start[EOMOTION_N_MAX], endc[EOMOTION_N_MAX];
    int is_end_box, rows = 0, n_box, r, i, k, c, s, flag, tot, k_in, pts, n_cut;
    int in_start[EOMOTION_N_MAX];
    short in_b[EOMOTION_N_MAX];
    c_float col[EO_MN], sc = D.m_umax, setup_time = 0;
    c_float *pmat = NULL, *F = NULL, *L = NULL, *tmp = NULL, *tmp2 = NULL;
    long long *keys = NULL;
    memset(q, 0, sizeof(*q));
    q->n = m;
    for (k = 0, c = 0; k < m; k++) {
        start[k] = c;
        c += b[k];
        endc[k] = c;
    }
    /* count the rows: boxes at samples 1 ... K-1, inside the first samples, the end */
    k_in = D.m_in_samples < K ? D.m_in_samples : K;
    pts = k_in * D.m_in_points;
    for (s = 1; s < K; s++) {
        int at_end = 0;
        for (k = 0; k < m; k++) at_end |= endc[k] == s;
        for (i = 0; i < n; i++)
            if (D.m_boxed[i] && (at_end || !D.m_affine[i])) rows++;
    }
    for (s = 1; s <= pts; s++)
        if (s % D.m_in_points != 0)
            for (i = 0; i < n; i++)
                if (D.m_boxed[i] && !D.m_affine[i]) rows++;
    n_box = rows + (free_end ? 1 : 0);
    rows = n_box + (free_end ? n - 1 : n);
    tot = m + rows;
    if (tot > EOMOTION_ROWS_MAX) return -1; /* (the state keeps the last solve's keys) */
    q->rows = rows;
    q->n_box = n_box;
    q->H = EO_ALLOC(sizeof(c_float) * (size_t)m * m);
    q->f = EO_ALLOC(sizeof(c_float) * (size_t)m);
    q->A = shared_a != NULL ? shared_a : EO_ALLOC(sizeof(c_float) * (size_t)rows * m);
    q->bu = EO_ALLOC(sizeof(c_float) * (size_t)tot);
    q->bl = EO_ALLOC(sizeof(c_float) * (size_t)tot);
    q->bu0 = EO_ALLOC(sizeof(c_float) * (size_t)tot);
    q->g = EO_ALLOC(sizeof(c_float) * (size_t)tot * EO_MP);
    q->uc = EO_ALLOC(sizeof(c_float) * (size_t)m * EO_MP);
    q->x = EO_ALLOC(sizeof(c_float) * (size_t)m);
    q->lam = EO_ALLOC(sizeof(c_float) * (size_t)tot);
    q->sense = EO_ALLOC(sizeof(int) * (size_t)tot);
    q->pos_rows = EO_ALLOC(sizeof(int) * (size_t)rows);
    q->keys_s = EO_ALLOC(sizeof(long long) * (size_t)tot);
    q->order = EO_ALLOC(sizeof(int) * (size_t)tot);
    keys = EO_ALLOC(sizeof(long long) * (size_t)tot);
    pmat = EO_ALLOC(sizeof(c_float) * (size_t)rows * EO_MP);
    F = EO_ALLOC(sizeof(c_float) * (size_t)m * EO_MP);
    L = EO_ALLOC(sizeof(c_float) * (size_t)m * m);
    tmp = EO_ALLOC(sizeof(c_float) * (size_t)m * (m > EO_MP ? m : EO_MP));
    tmp2 = EO_ALLOC(sizeof(c_float) * (size_t)m * EO_MP);
    if (!q->H || !q->f || !q->A || !q->bu || !q->bl || !q->bu0 || !q->g || !q->uc || !q->x ||
        !q->lam || !q->sense || !q->pos_rows || !q->keys_s || !q->order || !keys || !pmat ||
        !F || !L || !tmp || !tmp2) {
        flag = -1;
        goto done;
    }
    for (i = 0; i < rows * EO_MP; i++) pmat[i] = 0;
    for (k = 0; k < m; k++) keys[k] = key_of(-1, (long long)start[k] * 1000);
    /* [ModelQP._constraints]: the boxes at every sample for the states that are not affine
       over a held step, at the block ends for those that are (row order: by sample, then by
       state) */
    r = 0;
    for (s = 1; s < K; s++) {
        is_end_box = 0;
        for (k = 0; k < m; k++) is_end_box |= endc[k] == s;
        for (i = 0; i < n; i++) {
            if (!(D.m_boxed[i] && (is_end_box || !D.m_affine[i]))) continue;
            for (c = 0; c < m; c++) {
                gam_col(pf, start, b, s, c, col);
                q->A[r * m + c] = col[i] * sc;
            }
            for (c = 0; c < n; c++) pmat[r * EO_MP + 1 + c] = pw[(s * n + i) * n + c];
            q->bu0[m + r] = D.m_box[i] - D.m_margin;
            if (D.m_is_pos[i]) q->pos_rows[q->n_pos++] = r;
            keys[m + r] = key_of(i, (long long)s * 1000);
            r++;
        }
    }
    /* [ModelQP._inner_rows]: inside the first k_in samples, at m_in_points points each (not
       the sample ends), the blocking of those samples cut from the horizon's */
    n_cut = 0;
    {
        int left = k_in;
        for (k = 0; k < m && left > 0; k++) {
            in_b[n_cut] = (short)((b[k] < left ? b[k] : left) * D.m_in_points);
            left -= b[k] < left ? b[k] : left;
            in_start[n_cut] = n_cut == 0 ? 0 : in_start[n_cut - 1] + in_b[n_cut - 1];
            n_cut++;
        }
    }
    for (s = 1; s <= pts; s++) {
        if (s % D.m_in_points == 0) continue;
        for (i = 0; i < n; i++) {
            if (!(D.m_boxed[i] && !D.m_affine[i])) continue;
            for (c = 0; c < m; c++) q->A[r * m + c] = 0;
            for (c = 0; c < n_cut; c++) {
                gam_col(D.m_in_prefix, in_start, in_b, s, c, col);
                q->A[r * m + c] = col[i] * sc;
            }
            for (c = 0; c < n; c++) pmat[r * EO_MP + 1 + c] = D.m_in_powers[(s * n + i) * n + c];
            q->bu0[m + r] = D.m_box[i] - D.m_margin;
            if (D.m_is_pos[i]) q->pos_rows[q->n_pos++] = r;
            keys[m + r] = key_of(100 + i, ((long long)s * 1000 + D.m_in_points / 2) /
                                              D.m_in_points);
            r++;
        }
    }
    /* the end: at rest at the target (x_K = y_des r), or (approach) at rest anywhere inside
       the stroke (its position of interest boxed, N' x_K = 0 with N the rest's complement) */
    {
        c_float gk[EO_MN * EOMOTION_N_MAX];
        int e;
        for (c = 0; c < m; c++) {
            gam_col(pf, start, b, K, c, col);
            for (i = 0; i < n; i++) gk[i * m + c] = col[i];
        }
        if (free_end) {
            int ip = D.m_pos;
            for (c = 0; c < m; c++) q->A[r * m + c] = gk[ip * m + c] * sc;
            for (c = 0; c < n; c++) pmat[r * EO_MP + 1 + c] = pw[(K * n + ip) * n + c];
            q->bu0[m + r] = D.m_box[ip] - D.m_margin;
            q->pos_rows[q->n_pos++] = r;
            keys[m + r] = key_of(200, (long long)K * 1000);
            r++;
            for (e = 0; e < n - 1; e++, r++) {
                const c_float *nv = D.m_perp + e * n;
                for (c = 0; c < m; c++) {
                    c_float acc = 0;
                    for (i = 0; i < n; i++) acc += nv[i] * gk[i * m + c];
                    q->A[r * m + c] = acc * sc;
                }
                for (c = 0; c < n; c++) {
                    c_float acc = 0;
                    for (i = 0; i < n; i++) acc += nv[i] * pw[(K * n + i) * n + c];
                    pmat[r * EO_MP + 1 + c] = acc;
                }
                q->bu0[m + r] = 0;
                keys[m + r] = key_of(201 + e, (long long)K * 1000);
            }
        } else {
            for (e = 0; e < n; e++, r++) {
                for (c = 0; c < m; c++) q->A[r * m + c] = gk[e * m + c] * sc;
                pmat[r * EO_MP] = -D.m_rest[e];
                for (c = 0; c < n; c++) pmat[r * EO_MP + 1 + c] = pw[(K * n + e) * n + c];
                q->bu0[m + r] = 0;
                keys[m + r] = key_of(200 + e, (long long)K * 1000);
            }
        }
    }
    /* [ModelQP._objective]: H (m x m) and F (m x (n + 1)) of 1/2 u'Hu + (F p)'u */
    for (i = 0; i < m * m; i++) q->H[i] = 0;
    for (i = 0; i < m * EO_MP; i++) F[i] = 0;
    if (energy) {
        /* the loss sum_k z_k' Q(tau_k) z_k, z_k = [x at block k's start; u_k] = Zu u + Zx x0 */
        c_float cf[3];
        cf[0] = D.c1;
        cf[1] = D.m_kinetic ? 0 : D.c2;
        cf[2] = D.c3;
        for (k = 0; k < m; k++) {
            c_float Q[EO_MP * EO_MP], zu[EO_MP * EOMOTION_N_MAX];
            const c_float *cost = D.m_cost + (size_t)(b[k] - 1) * 3 * EO_MP * EO_MP;
            int a2, bb;
            for (i = 0; i < EO_MP * EO_MP; i++)
                Q[i] = cf[0] * cost[i] + cf[1] * cost[EO_MP * EO_MP + i] +
                       cf[2] * cost[2 * EO_MP * EO_MP + i];
            for (c = 0; c < m; c++) {
                if (k == 0) {
                    for (i = 0; i < n; i++) col[i] = 0;
                } else {
                    gam_col(pf, start, b, start[k], c, col);
                }
                for (i = 0; i < n; i++) zu[i * m + c] = col[i];
                zu[n * m + c] = c == k ? 1 : 0;
            }
            /* tmp = Q zu ((n+1) x m), then H += 2 zu' tmp, F += 2 tmp' zx */
            for (a2 = 0; a2 < EO_MP; a2++)
                for (c = 0; c < m; c++) {
                    c_float acc = 0;
                    for (bb = 0; bb < EO_MP; bb++) acc += Q[a2 * EO_MP + bb] * zu[bb * m + c];
                    tmp[a2 * m + c] = acc;
                }
            for (i = 0; i < m; i++)
                for (c = 0; c < m; c++) {
                    c_float acc = 0;
                    for (a2 = 0; a2 < EO_MP; a2++) acc += zu[a2 * m + i] * tmp[a2 * m + c];
                    q->H[i * m + c] += 2 * acc;
                }
            for (i = 0; i < m; i++)
                for (c = 0; c < n; c++) { /* zx = [powers[start_k]; 0] */
                    c_float acc = 0;
                    for (a2 = 0; a2 < n; a2++)
                        acc += tmp[a2 * m + i] * pw[(start[k] * n + a2) * n + c];
                    F[i * EO_MP + 1 + c] += 2 * acc;
                }
        }
        {
            c_float tr = 0;
            for (i = 0; i < m; i++) tr += q->H[i * m + i];
            for (i = 0; i < m; i++) q->H[i * m + i] += (c_float)1e-9 * tr / (c_float)m;
        }
    } else {
        /* sum_k tau_k (y_k - y_des)^2 + eps sum_k tau_k u_k^2 on the position of interest */
        c_float *gy = tmp, *py = tmp2; /* gy (m x m): block ends' positions; py (m x n) */
        int ip = D.m_pos;
        for (k = 0; k < m; k++) {
            for (c = 0; c < m; c++) {
                gam_col(pf, start, b, endc[k], c, col);
                gy[k * m + c] = col[ip];
            }
            for (c = 0; c < n; c++) py[k * n + c] = pw[(endc[k] * n + ip) * n + c];
        }
        for (i = 0; i < m; i++) {
            c_float s0 = 0;
            for (c = 0; c < m; c++) {
                c_float acc = 0;
                for (k = 0; k < m; k++) acc += gy[k * m + i] * ((c_float)b[k] * D.dt) * gy[k * m + c];
                q->H[i * m + c] = 2 * (acc + (i == c ? D.fast_effort * ((c_float)b[i] * D.dt) : 0));
            }
            for (k = 0; k < m; k++) s0 += gy[k * m + i] * ((c_float)b[k] * D.dt);
            F[i * EO_MP] = -2 * s0;
            for (c = 0; c < n; c++) {
                c_float acc = 0;
                for (k = 0; k < m; k++) acc += gy[k * m + i] * ((c_float)b[k] * D.dt) * py[k * n + c];
                F[i * EO_MP + 1 + c] = 2 * acc;
            }
        }
    }
    for (i = 0; i < m; i++) /* symmetrised, then scaled: the solver works on w = u / umax */
        for (c = 0; c < i; c++) {
            c_float h = (c_float)0.5 * (q->H[i * m + c] + q->H[c * m + i]);
            q->H[i * m + c] = q->H[c * m + i] = h;
        }
    for (i = 0; i < m * m; i++) q->H[i] = q->H[i] * sc * sc;
    for (i = 0; i < m * EO_MP; i++) F[i] *= sc;
    if (solve_shift(q->H, F, m, EO_MP, q->uc, L) < 0) {
        flag = -1;
        goto done;
    }
    /* bounds bu0 + g p over [w~ (m); rows], g = -[uc; A uc + P] */
    for (i = 0; i < m; i++) {
        q->f[i] = 0;
        q->bu0[i] = 1;
        for (c = 0; c < EO_MP; c++) q->g[i * EO_MP + c] = -q->uc[i * EO_MP + c];
    }
    for (r = 0; r < rows; r++)
        for (c = 0; c < EO_MP; c++) {
            c_float acc = 0;
            for (k = 0; k < m; k++) acc += q->A[r * m + k] * q->uc[k * EO_MP + c];
            q->g[(m + r) * EO_MP + c] = -(acc + pmat[r * EO_MP + c]);
        }
    for (i = 0; i < tot; i++) {
        q->sense[i] = i >= m + n_box ? 5 : 0;
        q->lam[i] = 0;
        q->bu[i] = q->bu0[i];
        q->bl[i] = -q->bu0[i];
    }
    sort_keys(keys, tot, q->keys_s, q->order);
    q->n_mutable = -1;
    q->qp.n = m;
    q->qp.m = tot;
    q->qp.ms = m;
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
        EO_FREE(q->work.settings);
        q->work.settings = NULL;
        goto done;
    }
    q->ready = 1;
    flag = 0;
done:
    EO_FREE(keys);
    EO_FREE(pmat);
    EO_FREE(F);
    EO_FREE(L);
    EO_FREE(tmp);
    EO_FREE(tmp2);
    return flag;
}

/* DAQP's sense bits of a multiplier [warm._sense_of] */
static int sense_of(c_float lam) { return lam > 0 ? 1 : (lam < 0 ? 3 : 0); }

/* [warm.HorizonWarmStart.before]: the last optimal solve's active set mapped onto q (shift
   steps later) into q->sense: each constraint onto the one of the last QP with the nearest key
   (of two as near, the smaller), none farther than EO_MATCH (inactive); the equalities their
   own. Returns whether that is q's own last working set (DAQP keeps it factorised). */
static int mqp_map(const eo_state *s, eo_qp *q, long shift) {
    int tot = q->n + q->rows, eq0 = q->n + q->n_box, k, own = q->n_mutable >= 0;
    int count = s->last_count, lo = 0;
    for (k = 0; k < tot; k++) { /* both key lists ascending: one merge */
        int ci = q->order[k], flag;
        long long key = q->keys_s[k] + (long long)shift * 1000;
        while (lo < count && s->last_keys[lo] < key) lo++; /* the first old key >= key */
        if (ci >= eq0) {
            flag = 5;
        } else {
            long long dl, dr;
            int left, right, best;
            left = lo - 1 < 0 ? 0 : lo - 1;
            right = lo > count - 1 ? count - 1 : lo;
            dl = s->last_keys[left] - key;
            dr = s->last_keys[right] - key;
            if (dl < 0) dl = -dl;
            if (dr < 0) dr = -dr;
            best = dl <= dr ? left : right;
            flag = (best == left ? dl : dr) > EO_MATCH ? 0 : s->last_flags[best];
        }
        if (own) {
            int mine = ci >= eq0 ? 5 : sense_of(q->lam[ci]);
            if (mine != flag) own = 0;
        }
        q->sense[ci] = flag;
    }
    return own;
}

/* [two_layer._TwoLayerMPC._solve, ModelQP.solve_state]: the inputs u (m) from x toward target
   with what is left of the step's iterations; stroke > ymax widens every position box */
static int mqp_solve(eo_state *s, int family, int j, const eo_real *x, eo_real target,
                     eo_real stroke, const c_float **u) {
    eo_qp *q;
    DAQPResult res;
    c_float p[EO_MP];
    int m, tot, i, c, flag, mask = DAQP_UPDATE_d;
    s->step_qps += 1;
    if (s->budget <= 0) {
        s->capped = 1;
        return EO_QP_CAPPED;
    }
#if EOMOTION_CONDENSE_ON_TARGET
    if (D.setup_cap > 0 && s->step_setups >= D.setup_cap &&
        !(s->slot.ready && s->slot_family == family && s->slot_j == j)) {
        s->capped = 1;
        return EO_QP_CAPPED;
    }
#endif
    q = qp_get(s, family, j);
    if (q == NULL) return EO_QP_FAILED;
    m = q->n;
    tot = m + q->rows;
    p[0] = target;
    for (i = 0; i < EO_MN; i++) p[1 + i] = x[i];
    for (i = 0; i < tot; i++) {
        const c_float *g = q->g + i * EO_MP;
        c_float shift = 0;
        for (c = 0; c < EO_MP; c++) shift += g[c] * p[c];
        q->bl[i] = -q->bu0[i] + shift;
        q->bu[i] = q->bu0[i] + shift;
    }
    if (stroke > D.ymax) {
        c_float extra = stroke - D.ymax;
        for (i = 0; i < q->n_pos; i++) {
            q->bu[m + q->pos_rows[i]] += extra;
            q->bl[m + q->pos_rows[i]] -= extra;
        }
    }
    if (!s->has_last) { /* nothing to map: from no active bound */
        for (i = 0; i < tot; i++) q->sense[i] = i >= m + q->n_box ? 5 : 0;
        mask |= DAQP_UPDATE_sense;
    } else if (!(s->last_family == family && s->last_j == j && s->last_clock == s->clock)) {
        if (!mqp_map(s, q, s->clock - s->last_clock)) mask |= DAQP_UPDATE_sense;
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
    q->n_mutable = res.exitflag > 0 ? 1 : -1; /* (here: whether its own set is known) */
    s->step_iters += res.iter;
    s->budget -= res.iter;
    for (i = 0; i < m; i++) {
        c_float acc = 0;
        for (c = 0; c < EO_MP; c++) acc += q->uc[i * EO_MP + c] * p[c];
        q->x[i] = (q->x[i] + acc) * D.m_umax;
    }
    *u = q->x;
    if (res.exitflag == 1) { /* [HorizonWarmStart.after] */
        int k, eq0 = m + q->n_box;
        for (k = 0; k < tot; k++) {
            int ci = q->order[k];
            s->last_keys[k] = q->keys_s[k];
            s->last_flags[k] = (signed char)(ci >= eq0 ? 0 : sense_of(q->lam[ci]));
        }
        s->last_count = tot;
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
        s->has_last = 0;
        return EO_QP_CAPPED;
    }
    return EO_QP_FAILED;
}

/* -- the model's step [steps.ModelStep] ------------------------------------------------------ */

/* [AxisModel.settled]: every state within tol of rest at target */
static int m_settled(const eo_real *x, eo_real target) {
    int i;
    for (i = 0; i < EO_MN; i++)
        if (eo_fabs(x[i] - target * D.m_rest[i]) > D.settle_tol) return 0;
    return 1;
}

/* [AxisModel.min_time_bound]: the rigid time-optimal time of (y, v), the centre of mass's on
   the two-mass axis; 0 for a user's model */
static eo_real m_min_time_bound(const eo_real *x, eo_real target) {
    eo_real y, v, vm = D.vmax;
    if (D.model_kind == 1) {
        y = x[D.m_pos];
        v = x[D.m_vel];
    } else if (D.model_kind == 2) {
        eo_real sh = D.m_share;
        y = (1 - sh) * x[0] + sh * x[2];
        v = (1 - sh) * x[1] + sh * x[3];
    } else {
        return 0;
    }
    v = v > vm ? vm : (v < -vm ? -vm : v);
    return min_time(D.amax, D.vmax, y, v, target);
}

static eo_real m_rate(const eo_real *x) {
    eo_real acc = 0;
    int i;
    for (i = 0; i < EO_MN; i++) acc += D.m_rate[i] * x[i];
    return acc;
}

/* the setpoint of the state after input u: the position of interest, its rate, the
   acceleration (the model's, or the input of a model without one) */
static void m_setpoint(eo_state *s, eo_real u) {
    s->m_u = u;
    s->y = s->x[D.m_pos];
    s->v = m_rate(s->x);
    s->u = D.m_acc < 0 ? u : s->x[D.m_acc];
}

/* [ModelStep.follow]: the plan of horizon j (its inputs in plan_u) kept for later steps */
static void m_follow(eo_state *s, int j, eo_real target) {
    memcpy(s->tail_u, s->plan_u, sizeof(c_float) * (size_t)D.n_blocks[j]);
    s->has_tail = 1;
    s->tail_j = j;
    s->tail_used = 1;
    s->tail_target = target;
}

/* the tail's next input (the plan's input held at sample tail_used); 0 if it has none left */
static int m_tail_next(eo_state *s, eo_real *u) {
    const short *b = D.blocks + D.offset[s->tail_j];
    int k = 0, i;
    for (i = 0; i < D.n_blocks[s->tail_j]; i++) {
        k += b[i];
        if (s->tail_used < k) {
            *u = s->tail_u[i];
            s->tail_used += 1;
            return 1;
        }
    }
    return 0;
}

/* [steps._interval]: the inputs in [-umax, umax] with |c + s u| <= box * scale on the rows
   that keep[] (NULL: every row), as lo, hi (lo > hi: none) */
static void m_interval(const eo_real *c, const int *keep, eo_real scale, eo_real *lo,
                       eo_real *hi) {
    int r;
    eo_real umax = D.m_umax, h = umax, l = -umax;
    for (r = 0; r < D.m_n_sub; r++) {
        eo_real sr = D.m_sub_u[r], box = D.m_sub_box[r] * scale, a, b;
        if (keep != NULL && !keep[r]) continue;
        if (sr == 0) {
            if (eo_fabs(c[r]) > box) {
                *lo = 1;
                *hi = -1;
                return;
            }
            continue;
        }
        a = (box - c[r]) / sr;
        b = (-box - c[r]) / sr;
        if (sr > 0) {
            if (a < h) h = a;
            if (b > l) l = b;
        } else {
            if (b < h) h = b;
            if (a > l) l = a;
        }
    }
    *lo = l;
    *hi = h;
}

/* [steps._least_crossing]: the inputs that cross the kept rows' boxes least, relative to
   each box (the least common widening that lets an input keep them all, by bisection) */
static void m_least_crossing(const eo_real *c, const int *keep, eo_real *lo, eo_real *hi) {
    eo_real r_lo = 0, r_hi = 0, umax = D.m_umax;
    int r, it;
    for (r = 0; r < D.m_n_sub; r++) {
        eo_real q;
        if (!keep[r]) continue;
        q = (eo_fabs(c[r]) + eo_fabs(D.m_sub_u[r]) * umax) / D.m_sub_box[r];
        if (q > r_hi) r_hi = q;
    }
    r_hi *= 1 + (eo_real)1e-9;
    m_interval(c, keep, r_hi, lo, hi);
    for (it = 0; it < 100; it++) {
        eo_real mid = (eo_real)0.5 * (r_lo + r_hi), l, h;
        if (!(r_lo < mid && mid < r_hi)) break;
        m_interval(c, keep, mid, &l, &h);
        if (l <= h) {
            r_hi = mid;
            *lo = l;
            *hi = h;
        } else {
            r_lo = mid;
        }
    }
}

/* [ModelStep._inside_between_samples]: u, or the input nearest it that keeps every box at
   the step's sub-sample points; where none does, the positions give way */
static eo_real m_inside(eo_state *s, eo_real u) {
    eo_real c[EOMOTION_N_SUB], lo, hi;
    int keep[EOMOTION_N_SUB], r, i, over = 0;
    for (r = 0; r < D.m_n_sub; r++) {
        eo_real acc = 0;
        for (i = 0; i < EO_MN; i++) acc += D.m_sub_x[r * EO_MN + i] * s->x[i];
        c[r] = acc;
        if (eo_fabs(acc + D.m_sub_u[r] * u) > D.m_sub_box[r]) over = 1;
    }
    if (!over) return u;
    for (r = 0; r < D.m_n_sub; r++) keep[r] = !D.m_sub_pos[r];
    m_interval(c, NULL, 1, &lo, &hi);
    s->has_tail = 0; /* the plan is left: replan from where the step ends */
    if (lo <= hi) return clip(u, lo, hi) ;
    m_interval(c, keep, 1, &lo, &hi);
    if (lo > hi) m_least_crossing(c, keep, &lo, &hi);
    return u > lo ? (u < hi ? u : hi) : (lo < hi ? lo : hi);
}

static eo_plan fastest(eo_state *s, const eo_real *st, eo_real target, int k_lb, int status,
                       eo_real stroke);

/* [ModelStep.fallback]: no horizon reaches the target */
static eo_real m_fallback(eo_state *s, eo_real target) {
    static const eo_real lams[4] = {(eo_real)0.5, (eo_real)0.25, (eo_real)0.125, 0};
    static const eo_real grows[3] = {1, 2, 4};
    eo_real aim = clip(target, -D.ymax, D.ymax), y, u, excursion, v, room;
    const c_float *w = NULL;
    int last = D.n_horizons - 1, i;
    if (s->has_tail && s->tail_target == target && m_tail_next(s, &u)) return u;
    s->has_tail = 0;
    if (mqp_solve(s, EO_APPROACH, last, s->x, aim, 0, &w) == EO_QP_OPTIMAL) return w[0];
    y = s->x[D.m_pos];
    for (i = 0; i < 4; i++) {
        eo_real nearer = y + lams[i] * (target - y);
        eo_plan p = fastest(s, s->x, nearer, 0, EOMOTION_FALLBACK, 0);
        if (p.has_u) {
            m_follow(s, p.j, nearer);
            return p.u0;
        }
    }
    /* a start that cannot stop inside the stroke: brake and come back time-optimally, the
       position boxes widened to what braking needs */
    excursion = D.ymax;
    for (i = 0; i < EO_MN; i++)
        if (D.m_rest[i] != 0 && eo_fabs(s->x[i]) > excursion) excursion = eo_fabs(s->x[i]);
    v = eo_fabs(s->x[D.m_vel]);
    room = eo_fabs(m_rate(s->x));
    if (room > v) v = room;
    if (v > D.vmax) v = D.vmax;
    room = v * v / D.amax + v * D.m_brake;
    room += (eo_real)0.01 * D.ymax;
    for (i = 0; i < 3; i++) {
        eo_real stroke = excursion + grows[i] * room;
        eo_plan p = fastest(s, s->x, aim, 0, EOMOTION_FALLBACK, stroke);
        if (p.has_u) {
            m_follow(s, p.j, target);
            return p.u0;
        }
        if (mqp_solve(s, EO_APPROACH, last, s->x, aim, stroke, &w) == EO_QP_OPTIMAL)
            return w[0];
    }
    return 0;
}

/* [ModelStep.apply]: u made admissible over the step, the state advanced */
static int m_apply(eo_state *s, eo_real u, int status, eo_real target) {
    eo_real umax = D.m_umax, xn[EO_MN];
    int i, c, any = 0, near = 1;
    u = u > umax ? umax : (u < -umax ? -umax : u);
    u = m_inside(s, u);
    for (i = 0; i < EO_MN; i++) { /* x = Ad x + Bd u */
        eo_real acc = 0;
        for (c = 0; c < EO_MN; c++) acc += D.m_powers[(EO_MN + i) * EO_MN + c] * s->x[c];
        xn[i] = acc + D.m_prefix[EO_MN + i] * u;
    }
    for (i = 0; i < EO_MN; i++) {
        if (D.m_boxed[i] && eo_fabs(xn[i]) > D.m_box[i]) {
            any = 1;
            if (!(eo_fabs(xn[i]) <= D.m_box[i] * (1 + (eo_real)1e-12))) near = 0;
        }
    }
    if (any && near) /* an input that lands on a box can round an ulp past it */
        for (i = 0; i < EO_MN; i++)
            if (D.m_boxed[i]) xn[i] = clip(xn[i], -D.m_box[i], D.m_box[i]);
    for (i = 0; i < EO_MN; i++) s->x[i] = xn[i];
    if (m_settled(s->x, target)) status = EOMOTION_SETTLED;
    m_setpoint(s, u);
    return status;
}

static eo_plan plan_b(eo_state *s, const eo_real *st, eo_real target, int has_ttg, eo_real ttg,
                      int k_lb);

/* [two_layer._TwoLayerMPC.step_plan] with a model's step */
static int model_step(eo_state *s, eo_real target, int has_ttg, eo_real ttg) {
    eo_plan p = {EOMOTION_SETTLED, 0, 0, 0, 0};
    eo_real u;
    int i;
    s->budget = D.iter_cap > 0 ? D.iter_cap : EO_NO_CAP;
    s->capped = 0;
    if (!m_settled(s->x, target)) { /* [ModelStep.plan] */
        eo_real edge = D.ymax - 2 * D.m_margin, aim = clip(target, -edge, edge);
        int k_lb = to_samples(m_min_time_bound(s->x, aim) / D.dt - EO_MODEL_EPS, 1);
        p = plan_b(s, s->x, aim, has_ttg, ttg, k_lb);
    }
    s->clock += 1;
    if (p.status == EOMOTION_SETTLED) { /* [ModelStep.settle] */
        for (i = 0; i < EO_MN; i++) s->x[i] = target * D.m_rest[i];
        s->has_tail = 0;
        m_setpoint(s, 0);
        return EOMOTION_SETTLED;
    }
    if (p.has_u) {
        u = p.u0;
        s->prev_samples = p.samples;
        m_follow(s, p.j, target);
    } else {
        if (s->capped) s->budget = EO_NO_CAP;
        u = m_fallback(s, target);
    }
    return m_apply(s, u, p.status, target);
}
