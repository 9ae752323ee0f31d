/* Phase-resetting CPG, Aoi, Yamashita & Tsuchiya, PRE 83, 061909 (2011), Sec. II B.
 *
 * Rhythm generator: dphi_i/dt = omega + g1_i + g2_i (Eq. 2), omega = 2pi/(T_sw+T_st) (Eq. 3),
 * g1_i = -sum_j K_ij sin(phi_i - phi_j - Delta*_ij) (Eq. 6), g2_i = resetting to phi_AEP at
 * landing (Eq. 7). Pattern formation (Sec. II B 2, Fig. 3): swing curve PEP -> AEP, late
 * descent below the stance line, straight stance line LP -> PEP, 2-link inverse kinematics.
 *
 * controllers/twin.py implements the same arithmetic in the same order; keep them in step.
 *
 * The same code is KuramotoCPG when the framework sets par.reset_enabled = 0 and par.all_pairs = 1
 * (from its generated config.h): g2 = 0 (no resetting; a touchdown still switches the leg from swing
 * to stance, and the stance line then runs from the touchdown phase to 2pi), K_ij = K_all for all
 * pairs i != j and Delta*_ij = psi_i - psi_j from a gait preset (or Delta as set, gait = 0).
 */
#include "model.h"
#include "fw_model.h"
#include "gaits.h" /* generated from controllers/variables.py by build.py */

#include <math.h>
#include <stdio.h>

double cpg_omega(const CPGParameters *p) { return CPG_TWO_PI / (p->T_sw + p->T_st); }

double cpg_phi_aep(const CPGParameters *p) {
    double beta = p->T_st / (p->T_sw + p->T_st); /* duty factor, Eq. 3 */
    return CPG_TWO_PI * (1.0 - beta);
}

double cpg_elapsed(const CPGModel *m) { return m->st.t_base + (double)m->st.n * m->st.h; }

static double wrap_2pi(double phi) {
    double w = fmod(phi, CPG_TWO_PI);
    if (w < 0.0) w += CPG_TWO_PI;
    if (w >= CPG_TWO_PI) w = 0.0;
    return w;
}

static int knee_dir(const CPGParameters *p, int i) { return i < 2 ? p->knee_dir_fore : p->knee_dir_hind; }

/* the forward shift of limb i's stance-line centre from below its hip */
static double x_offset(const CPGParameters *p, int i) {
    return p->x_offset + (i < 2 ? p->x_offset_fore : p->x_offset_hind);
}

/* ---------- parameter check ---------- */

#define FAIL(...) do { snprintf(msg, msg_len, __VA_ARGS__); return 1; } while (0)

int cpg_check_parameters(const CPGParameters *p, char *msg, size_t msg_len) {
    int i, j;
    double r_max, x_far, r_far;
    if (!(p->T_sw > 0.0 && isfinite(p->T_sw))) FAIL("T_sw = %g s must be > 0 (Eq. 3)", p->T_sw);
    if (!(p->T_st > 0.0 && isfinite(p->T_st))) FAIL("T_st = %g s must be > 0 (Eq. 3)", p->T_st);
    if (!(p->D >= 0.0 && isfinite(p->D))) FAIL("D = %g m must be >= 0", p->D);
    for (i = 0; i < CPG_N_LIMBS; i++)
        for (j = 0; j < CPG_N_LIMBS; j++) {
            if (!(p->K[i][j] >= 0.0 && isfinite(p->K[i][j])))
                FAIL("K_%d_%d = %g 1/s must be finite and >= 0 (Eq. 6)", i + 1, j + 1, p->K[i][j]);
            if (!isfinite(p->Delta[i][j])) FAIL("Delta_%d_%d = %g rad must be finite", i + 1, j + 1, p->Delta[i][j]);
        }
    if (!(p->ramp_time >= 0.0 && isfinite(p->ramp_time))) FAIL("ramp_time = %g s must be >= 0", p->ramp_time);
    if (!(p->l1 > 0.0 && isfinite(p->l1))) FAIL("l1 = %g m must be > 0", p->l1);
    if (!(p->l2 > 0.0 && isfinite(p->l2))) FAIL("l2 = %g m must be > 0", p->l2);
    if (!(p->reach_fraction > 0.0 && p->reach_fraction <= 1.0))
        FAIL("reach_fraction = %g must be in (0, 1]", p->reach_fraction);
    if (!(p->hip_height > 0.0 && isfinite(p->hip_height))) FAIL("hip_height = %g m must be > 0", p->hip_height);
    if (!(p->swing_height >= 0.0 && isfinite(p->swing_height)))
        FAIL("swing_height = %g m must be >= 0", p->swing_height);
    if (!(p->hip_height - p->swing_height > fabs(p->l1 - p->l2)))
        FAIL("swing_height = %g m with hip_height = %g m: the swing apex must stay more than |l1 - l2| = %g m "
             "below the hip", p->swing_height, p->hip_height, fabs(p->l1 - p->l2));
    if (!isfinite(p->x_offset)) FAIL("x_offset = %g m must be finite", p->x_offset);
    if (!isfinite(p->x_offset_fore)) FAIL("x_offset_fore = %g m must be finite", p->x_offset_fore);
    if (!isfinite(p->x_offset_hind)) FAIL("x_offset_hind = %g m must be finite", p->x_offset_hind);
    r_max = p->reach_fraction * (p->l1 + p->l2);
    for (i = 0; i < CPG_N_LIMBS; i += 2) {
        x_far = fabs(x_offset(p, i)) + 0.5 * p->D;
        r_far = sqrt(x_far * x_far + p->hip_height * p->hip_height);
        if (r_far > r_max)
            FAIL("D = %g m, hip_height = %g m, x_offset = %g m (%s): stance-line end is %g m from the hip, beyond "
                 "the reach reach_fraction*(l1+l2) = %g m", p->D, p->hip_height, x_offset(p, i),
                 i < 2 ? "fore, with x_offset_fore" : "hind, with x_offset_hind", r_far, r_max);
    }
    if (!(p->descent_rate >= 0.0 && isfinite(p->descent_rate)))
        FAIL("descent_rate = %g m/s must be >= 0", p->descent_rate);
    if (!(p->debounce_time >= 0.0 && isfinite(p->debounce_time)))
        FAIL("debounce_time = %g s must be >= 0", p->debounce_time);
    if (!(p->arm_fraction >= 0.0 && p->arm_fraction <= 1.0))
        FAIL("arm_fraction = %g must be in [0, 1]", p->arm_fraction);
    if (p->landing_position != CPG_LP_COMMANDED && p->landing_position != CPG_LP_MEASURED)
        FAIL("landing_position = %d must be 0 (the commanded tip) or 1 (the measured tip)", p->landing_position);
    if (p->late_foot < CPG_LATE_VERTICAL || p->late_foot > CPG_LATE_HOLD)
        FAIL("late_foot = %d must be 0 (vertical descent), 1 (the closed curve) or 2 (held at the AEP)", p->late_foot);
    for (i = 0; i < CPG_N_LIMBS; i++)
        if (!(p->phi0[i] >= 0.0 && p->phi0[i] < CPG_TWO_PI)) FAIL("phi0_%d = %g rad must be in [0, 2pi)", i + 1, p->phi0[i]);
    if (!(p->internal_step >= 0.0 && isfinite(p->internal_step)))
        FAIL("internal_step = %g s must be >= 0", p->internal_step);
    if (p->knee_dir_fore != 1 && p->knee_dir_fore != -1) FAIL("knee_dir_fore = %d must be +1 or -1", p->knee_dir_fore);
    if (p->knee_dir_hind != 1 && p->knee_dir_hind != -1) FAIL("knee_dir_hind = %d must be +1 or -1", p->knee_dir_hind);
    if (p->gait < 0 || p->gait > 3) FAIL("gait = %d must be 0 (Delta_i_j as set), 1 walk, 2 trot or 3 pace", p->gait);
    if (!(p->K_all >= 0.0 && isfinite(p->K_all))) FAIL("K_all = %g 1/s must be finite and >= 0 (Eq. 6)", p->K_all);
    if (!(p->clamp_gain >= 0.0 && isfinite(p->clamp_gain)))
        FAIL("clamp_gain = %g 1/s must be finite and >= 0", p->clamp_gain);
    if (!isfinite(p->clamp_delta_13)) FAIL("clamp_delta_13 = %g rad must be finite", p->clamp_delta_13);
    return 0;
}

/* ---------- rhythm generator ---------- */

/* Gait presets psi_i (rad), Delta*_ij = psi_i - psi_j; rows 1..3 = walk, trot, pace (GAIT_PSI in
 * controllers/variables.py, generated into gaits.h: one definition). */
static const double CPG_GAIT_PSI[4][CPG_N_LIMBS] = CPG_GAIT_PSI_INIT;

/* The coupling of Eq. 6 in force: K and Delta as set, or (all_pairs) K_all and the gait preset; plus the
 * clamp terms C, Dc of the contract's clamp feature on the pairs 1-3, 3-1, 2-4, 4-2. */
static void coupling(const CPGParameters *p, double K[CPG_N_LIMBS][CPG_N_LIMBS],
                     double Delta[CPG_N_LIMBS][CPG_N_LIMBS], double C[CPG_N_LIMBS][CPG_N_LIMBS],
                     double Dc[CPG_N_LIMBS][CPG_N_LIMBS]) {
    int i, j;
    for (i = 0; i < CPG_N_LIMBS; i++)
        for (j = 0; j < CPG_N_LIMBS; j++) {
            C[i][j] = 0.0;
            Dc[i][j] = 0.0;
            if (!p->all_pairs) {
                K[i][j] = p->K[i][j];
                Delta[i][j] = p->Delta[i][j];
                continue;
            }
            K[i][j] = i == j ? 0.0 : p->K_all;
            Delta[i][j] = p->gait > 0 ? CPG_GAIT_PSI[p->gait][i] - CPG_GAIT_PSI[p->gait][j] : p->Delta[i][j];
        }
    if (p->clamp_gain != 0.0) {
        C[0][2] = C[2][0] = C[1][3] = C[3][1] = p->clamp_gain;
        Dc[0][2] = Dc[1][3] = p->clamp_delta_13;
        Dc[2][0] = Dc[3][1] = -p->clamp_delta_13;
    }
}

/* Right-hand side of Eq. 2 between landings (g2 = 0): omega + g1_i, Eq. 6 (with the clamp terms in the
 * order of j, so a clamp on an uncoupled pair gives the same arithmetic as setting K_ij, Delta_ij). */
static void phase_velocity(double K[CPG_N_LIMBS][CPG_N_LIMBS], double Delta[CPG_N_LIMBS][CPG_N_LIMBS],
                           double C[CPG_N_LIMBS][CPG_N_LIMBS], double Dc[CPG_N_LIMBS][CPG_N_LIMBS],
                           double omega, const double phi[], double dphi[]) {
    int i, j;
    for (i = 0; i < CPG_N_LIMBS; i++) {
        double g1 = 0.0;
        for (j = 0; j < CPG_N_LIMBS; j++) {
            if (K[i][j] != 0.0) g1 -= K[i][j] * sin(phi[i] - phi[j] - Delta[i][j]);
            if (C[i][j] != 0.0) g1 -= C[i][j] * sin(phi[i] - phi[j] - Dc[i][j]);
        }
        dphi[i] = omega + g1;
    }
}

/* Classical RK4 over h in n_sub equal substeps. */
static void integrate_phases(const CPGParameters *p, double phi[], double h, int n_sub) {
    double K[CPG_N_LIMBS][CPG_N_LIMBS], Delta[CPG_N_LIMBS][CPG_N_LIMBS];
    double C[CPG_N_LIMBS][CPG_N_LIMBS], Dc[CPG_N_LIMBS][CPG_N_LIMBS];
    double omega = cpg_omega(p);
    double dt = h / (double)n_sub, half = 0.5 * dt, sixth = dt / 6.0;
    double k1[CPG_N_LIMBS], k2[CPG_N_LIMBS], k3[CPG_N_LIMBS], k4[CPG_N_LIMBS], y[CPG_N_LIMBS];
    int s, i;
    coupling(p, K, Delta, C, Dc);
    for (s = 0; s < n_sub; s++) {
        phase_velocity(K, Delta, C, Dc, omega, phi, k1);
        for (i = 0; i < CPG_N_LIMBS; i++) y[i] = phi[i] + half * k1[i];
        phase_velocity(K, Delta, C, Dc, omega, y, k2);
        for (i = 0; i < CPG_N_LIMBS; i++) y[i] = phi[i] + half * k2[i];
        phase_velocity(K, Delta, C, Dc, omega, y, k3);
        for (i = 0; i < CPG_N_LIMBS; i++) y[i] = phi[i] + dt * k3[i];
        phase_velocity(K, Delta, C, Dc, omega, y, k4);
        for (i = 0; i < CPG_N_LIMBS; i++) phi[i] = phi[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

/* ---------- pattern formation (Sec. II B 2, Fig. 3) ---------- */

/* Stride ramp (Sec. III A): D_eff = D (1 - cos(pi t / ramp_time)) / 2, C1 at both ends. */
static double stride(const CPGParameters *p, double t) {
    if (p->ramp_time > 0.0 && t < p->ramp_time) return p->D * (0.5 * (1.0 - cos(CPG_PI * t / p->ramp_time)));
    return p->D;
}

/* Commanded tip of limb i relative to its hip (x forward, z up), from its mode and phase. */
static void tip_target(const CPGModel *m, int i, double D_eff, double phi_aep, double *x, double *z) {
    const CPGParameters *p = &m->par;
    double phi = m->st.phi[i];
    double z_line = -p->hip_height;
    double x0 = x_offset(p, i);
    double x_pep = x0 - 0.5 * D_eff, x_aep = x0 + 0.5 * D_eff;
    if (m->st.mode[i] == CPG_SWING) {
        /* upper arc of the closed curve: u = 0 at PEP (phi = 0), u = 1 at AEP (phi = phi_AEP) */
        double u = phi / phi_aep;
        if (u < 0.0) u = 0.0;
        if (u > 1.0) u = 1.0;
        *x = x_pep + D_eff * (0.5 * (1.0 - cos(CPG_PI * u)));
        *z = z_line + p->swing_height * sin(CPG_PI * u);
    } else if (m->st.mode[i] == CPG_LATE) {
        /* Past the AEP without a touchdown. Sec. II B 2 says only that the swing curve "continues
         * until the limb tip touches the ground"; how it continues is the late_foot option. */
        if (p->late_foot == CPG_LATE_CLOSED_CURVE) {
            /* the closed curve's lower arc, the upper arc mirrored below the stance line: from the AEP
             * back to the PEP over the stance phases phi_AEP..2pi, depth swing_height at mid-way */
            double u = 1.0 + (phi - phi_aep) / (CPG_TWO_PI - phi_aep);
            if (u > 2.0) u = 2.0;
            *x = x_pep + D_eff * (0.5 * (1.0 - cos(CPG_PI * u)));
            *z = z_line + p->swing_height * sin(CPG_PI * u);
        } else if (p->late_foot == CPG_LATE_HOLD) {
            /* held at the AEP on the stance line until the ground comes to it */
            *x = x_aep;
            *z = z_line;
        } else {
            /* straight down from the AEP at descent_rate (per nominal phase rate omega), clamped at
             * reach_fraction*(l1+l2) */
            double r_max = p->reach_fraction * (p->l1 + p->l2);
            double depth = p->descent_rate * (phi - phi_aep) / cpg_omega(p);
            double z_min = -sqrt(r_max * r_max - x_aep * x_aep);
            if (depth < 0.0) depth = 0.0;
            *x = x_aep;
            *z = z_line - depth;
            if (*z < z_min) *z = z_min;
        }
    } else {
        /* stance: straight line LP -> PEP, linear in phase from phi_start (= phi_AEP at landing) to 2pi */
        double s = (phi - m->st.phi_start[i]) / (CPG_TWO_PI - m->st.phi_start[i]);
        if (s < 0.0) s = 0.0;
        if (s > 1.0) s = 1.0;
        *x = m->st.lp_x[i] + (x_pep - m->st.lp_x[i]) * s;
        *z = m->st.lp_z[i] + (z_line - m->st.lp_z[i]) * s;
    }
}

/* Two-link forward kinematics in the contract's convention (the tip relative to the hip, body frame). */
static void forward_kinematics(double t1, double t2, double l1, double l2, double *x, double *z) {
    *x = -l1 * sin(t1) - l2 * sin(t1 + t2);
    *z = -l1 * cos(t1) - l2 * cos(t1 + t2);
}

/* Two-link inverse kinematics in the contract's convention:
 * x = -l1 sin t1 - l2 sin(t1+t2), z = -l1 cos t1 - l2 cos(t1+t2); knee forward <=> t2 > 0. */
static void inverse_kinematics(double x, double z, double l1, double l2, int kdir, double *t1, double *t2) {
    double c = (x * x + z * z - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    double q2;
    if (c > 1.0) c = 1.0;
    if (c < -1.0) c = -1.0;
    q2 = (double)kdir * acos(c);
    *t1 = atan2(-x, -z) - atan2(l2 * sin(q2), l1 + l2 * cos(q2));
    *t2 = q2;
}

void cpg_update_outputs(CPGModel *m) {
    const CPGParameters *p = &m->par;
    double phi_aep = cpg_phi_aep(p);
    double D_eff = stride(p, cpg_elapsed(m));
    int i;
    m->out.D_eff = D_eff;
    for (i = 0; i < CPG_N_LIMBS; i++) {
        double x, z;
        tip_target(m, i, D_eff, phi_aep, &x, &z);
        m->out.tip_x[i] = x;
        m->out.tip_z[i] = z;
        inverse_kinematics(x, z, p->l1, p->l2, knee_dir(p, i), &m->out.theta_ref[i][0], &m->out.theta_ref[i][1]);
        m->out.phase[i] = wrap_2pi(m->st.phi[i]);
        m->out.mode[i] = m->st.mode[i];
        m->out.stance[i] = m->st.mode[i] == CPG_STANCE;
    }
}

void cpg_initialize(CPGModel *m) {
    const CPGParameters *p = &m->par;
    double phi_aep = cpg_phi_aep(p);
    int i;
    m->st.n = 0;
    m->st.h = 0.0;
    m->st.t_base = 0.0;
    for (i = 0; i < CPG_N_LIMBS; i++) {
        m->st.phi[i] = p->phi0[i];
        m->st.armed[i] = 0;
        m->st.t_last_touch[i] = 0.0;
        m->st.phi_start[i] = phi_aep;
        m->st.lp_x[i] = x_offset(p, i) + 0.5 * stride(p, 0.0); /* LP = AEP */
        m->st.lp_z[i] = -p->hip_height;
        m->st.mode[i] = p->phi0[i] >= phi_aep ? CPG_STANCE : CPG_SWING;
        m->out.landings[i] = 0;
        m->out.phi_land[i] = 0.0;
    }
    cpg_update_outputs(m);
}

void cpg_do_step(CPGModel *m, double h) {
    const CPGParameters *p = &m->par;
    double phi_aep, t_now, D_eff;
    int i, n_sub = 1;

    /* The clock is an integer step count times h; a new h (beyond round-off) starts a new count. */
    if (m->st.h == 0.0 || fabs(h - m->st.h) > 1e-9 * m->st.h) {
        m->st.t_base = m->st.t_base + (double)m->st.n * m->st.h;
        m->st.n = 0;
        m->st.h = h;
    }
    h = m->st.h;
    if (p->internal_step > 0.0 && p->internal_step < h) n_sub = (int)ceil(h / p->internal_step - 1e-9);

    /* (1) Eq. 2 with g2 = 0 over the step */
    integrate_phases(p, m->st.phi, h, n_sub);
    m->st.n += 1;
    t_now = cpg_elapsed(m);
    phi_aep = cpg_phi_aep(p);
    D_eff = stride(p, t_now);

    for (i = 0; i < CPG_N_LIMBS; i++) {
        int contact = m->in.contact[i] != 0;
        /* (2) phase crossings: stance ends at 2pi (PEP); a swing reaching phi_AEP unlanded turns late */
        if (m->st.mode[i] == CPG_STANCE && m->st.phi[i] >= CPG_TWO_PI) {
            m->st.phi[i] = fmod(m->st.phi[i], CPG_TWO_PI);
            m->st.mode[i] = CPG_SWING;
            m->st.armed[i] = 0;
            m->st.t_last_touch[i] = t_now;
        }
        if (m->st.mode[i] == CPG_SWING && m->st.phi[i] >= phi_aep) m->st.mode[i] = CPG_LATE;
        if (!p->reset_enabled && m->st.mode[i] == CPG_LATE && m->st.phi[i] >= CPG_TWO_PI) {
            /* no resetting: a foot that found no ground by the PEP phase starts its next swing */
            m->st.phi[i] = fmod(m->st.phi[i], CPG_TWO_PI);
            m->st.mode[i] = CPG_SWING;
            m->st.armed[i] = 0;
            m->st.t_last_touch[i] = t_now;
        }
        if (m->st.mode[i] == CPG_STANCE) continue; /* contact chatter in stance is ignored */

        /* (3) landing -> phase resetting, Eq. 7: phi_i jumps to phi_AEP; LP = the tip at this instant
         * ("a straight line from the landing position (LP) to the PEP", Sec. II B 2): the commanded
         * tip, or the tip measured from the joint angles (landing_position). Without resetting the
         * phase runs on and the stance line starts at the touchdown phase. */
        if (contact && m->st.armed[i]) {
            double x, z;
            if (p->landing_position == CPG_LP_MEASURED)
                forward_kinematics(m->in.theta[i][0], m->in.theta[i][1], p->l1, p->l2, &x, &z);
            else
                tip_target(m, i, D_eff, phi_aep, &x, &z);
            m->st.lp_x[i] = x;
            m->st.lp_z[i] = z;
            m->out.phi_land[i] = wrap_2pi(m->st.phi[i]);
            if (p->reset_enabled) m->st.phi[i] = phi_aep;
            m->st.phi_start[i] = m->st.phi[i];
            m->st.mode[i] = CPG_STANCE;
            m->out.landings[i] += 1;
        } else if (contact) {
            m->st.t_last_touch[i] = t_now; /* lift-off chatter or grazing: restart the debounce */
        } else if (!m->st.armed[i] && (t_now - m->st.t_last_touch[i]) + 0.5 * h >= p->debounce_time &&
                   (m->st.mode[i] == CPG_LATE || m->st.phi[i] >= p->arm_fraction * phi_aep)) {
            m->st.armed[i] = 1;
        }
    }
    /* (4) joint targets from the new phases */
    cpg_update_outputs(m);
}

/* ---------- the framework's model API (fw_model.h) ---------- */

int fw_check_parameters(const CPGModel *m, char *msg, size_t msg_len) {
    return cpg_check_parameters(&m->par, msg, msg_len);
}

void fw_initialize(CPGModel *m) { cpg_initialize(m); }

void fw_update_outputs(CPGModel *m) { cpg_update_outputs(m); }

double fw_elapsed(const CPGModel *m) { return cpg_elapsed(m); }

void fw_do_step(CPGModel *m, double h, fw_event_fn event, void *ctx) {
    int before[CPG_N_LIMBS], i;
    if (!event) {
        cpg_do_step(m, h);
        return;
    }
    for (i = 0; i < CPG_N_LIMBS; i++) before[i] = m->out.landings[i];
    cpg_do_step(m, h);
    for (i = 0; i < CPG_N_LIMBS; i++)
        if (m->out.landings[i] != before[i])
            event(ctx, "limb %d landed at phase %.6f rad%s", i + 1, m->out.phi_land[i],
                  m->par.reset_enabled ? ", reset to phi_AEP" : " (no reset)");
}
