/* CResetCPG: the equations (see model.h). Implements the framework's model API, fw_model.h. */
#include "model.h"
#include "fw_model.h"

#include <math.h>
#include <stdio.h>

#define PI 3.14159265358979323846
#define TWO_PI (2.0 * PI)
#define L1 0.08            /* m, the body's links (Table I) */
#define L2 0.08
#define DEBOUNCE_S 0.005   /* s off the ground before a touchdown counts (lift-off chatter) */
#define MAX_DESCENT 0.015  /* m, how far a late foot goes below the stance line */
enum { SWING = 0, LATE = 1, STANCE = 2 };

static const int KNEE[N_LIMBS] = {1, 1, -1, -1}; /* the body's knees: fore forward, hind backward */

static double phi_aep(const CResetCPG *m) { return TWO_PI * m->T_sw / (m->T_sw + m->T_st); } /* 2pi(1-beta) */

static double stride(const CResetCPG *m, double t) {
    if (m->ramp_time <= 0.0 || t >= m->ramp_time) return m->D;
    return m->D * 0.5 * (1.0 - cos(PI * t / m->ramp_time));
}

double fw_elapsed(const CResetCPG *m) { return (double)m->n * m->h; }

int fw_check_parameters(const CResetCPG *m, char *msg, size_t msg_len) {
    int i;
    if (!(m->T_sw > 0.0) || !(m->T_st > 0.0)) {
        snprintf(msg, msg_len, "T_sw = %g s and T_st = %g s must be > 0", m->T_sw, m->T_st);
        return 1;
    }
    if (!(m->hip_height > 0.0) || hypot(0.5 * m->D, m->hip_height) > 0.99 * (L1 + L2)) {
        snprintf(msg, msg_len, "D = %g m, hip_height = %g m: the stance line is out of the leg's reach", m->D,
                 m->hip_height);
        return 1;
    }
    for (i = 0; i < N_LIMBS; i++)
        if (!(m->phi0[i] >= 0.0 && m->phi0[i] < TWO_PI)) {
            snprintf(msg, msg_len, "phi0_%d = %g rad must be in [0, 2pi)", i + 1, m->phi0[i]);
            return 1;
        }
    return 0;
}

static void tip(const CResetCPG *m, int i, double phi, double D, double *x, double *z) {
    double line = -m->hip_height, a = phi_aep(m);
    if (m->mode[i] == SWING) { /* half-sine arc PEP -> AEP */
        double u = phi / a;
        *x = -0.5 * D + D * 0.5 * (1.0 - cos(PI * u));
        *z = line + m->swing_height * sin(PI * u);
    } else if (m->mode[i] == LATE) { /* straight down from the AEP at the swing's final speed */
        double omega = TWO_PI / (m->T_sw + m->T_st), rate = PI * m->swing_height / m->T_sw;
        *x = 0.5 * D;
        *z = fmax(line - rate * (phi - a) / omega, line - MAX_DESCENT);
    } else { /* stance: from the landing point to the PEP */
        double s = (phi - a) / (TWO_PI - a);
        *x = m->lp_x[i] + (-0.5 * D - m->lp_x[i]) * s;
        *z = m->lp_z[i] + (line - m->lp_z[i]) * s;
    }
}

void fw_update_outputs(CResetCPG *m) {
    int i;
    double D = stride(m, fw_elapsed(m));
    for (i = 0; i < N_LIMBS; i++) {
        double x, z, c, t2;
        tip(m, i, m->phi[i], D, &x, &z);
        c = (x * x + z * z - L1 * L1 - L2 * L2) / (2.0 * L1 * L2);
        t2 = KNEE[i] * acos(fmax(-1.0, fmin(1.0, c)));
        m->theta_ref[i][0] = atan2(-x, -z) - atan2(L2 * sin(t2), L1 + L2 * cos(t2));
        m->theta_ref[i][1] = t2;
        m->phase[i] = fmod(m->phi[i], TWO_PI);
    }
}

void fw_initialize(CResetCPG *m) {
    int i;
    double a = phi_aep(m);
    m->n = 0;
    if (!(m->h > 0.0)) m->h = 1e-4; /* until the first doStep tells the step */
    for (i = 0; i < N_LIMBS; i++) {
        m->phi[i] = m->phi0[i];
        m->mode[i] = m->phi0[i] >= a ? STANCE : SWING; /* a limb past phi_AEP stands, from the AEP */
        m->lp_x[i] = 0.0;                               /* standing: the stride is 0 at t = 0 */
        m->lp_z[i] = -m->hip_height;
        m->off_since[i] = 0.0;
        m->landings[i] = 0;
    }
    fw_update_outputs(m);
}

void fw_do_step(CResetCPG *m, double h, fw_event_fn event, void *ctx) {
    int i;
    double omega = TWO_PI / (m->T_sw + m->T_st), a = phi_aep(m), k = m->K_lr, t, D, *p = m->phi;
    double dp[N_LIMBS];
    m->h = h;
    /* Eqs. 2, 6, 9: left-right coupling to the desired difference pi (explicit Euler over the step) */
    dp[0] = omega - k * sin(p[0] - p[1] - PI);
    dp[1] = omega - k * sin(p[1] - p[0] + PI);
    dp[2] = omega - k * sin(p[2] - p[3] - PI);
    dp[3] = omega - k * sin(p[3] - p[2] + PI);
    for (i = 0; i < N_LIMBS; i++) p[i] += dp[i] * h;
    m->n += 1;
    t = fw_elapsed(m);
    D = stride(m, t);
    for (i = 0; i < N_LIMBS; i++) {
        int armed;
        if (m->mode[i] == STANCE && p[i] >= TWO_PI) { /* the PEP: lift off */
            p[i] -= TWO_PI;
            m->mode[i] = SWING;
            m->off_since[i] = t;
        }
        if (m->mode[i] == SWING && p[i] >= a) m->mode[i] = LATE; /* no touchdown yet: descend further */
        if (m->mode[i] == STANCE) continue;
        /* a touchdown counts once the foot has been off the ground DEBOUNCE_S and past mid-swing */
        armed = t - m->off_since[i] >= DEBOUNCE_S && (p[i] >= 0.5 * a || m->mode[i] == LATE);
        if (m->contact[i] && armed) { /* Eq. 7: reset to phi_AEP; the stance starts where the tip is */
            tip(m, i, p[i], D, &m->lp_x[i], &m->lp_z[i]);
            if (event) event(ctx, "limb %d touched down at phase %.6f rad, reset to phi_AEP", i + 1, p[i]);
            p[i] = a;
            m->mode[i] = STANCE;
            m->landings[i] += 1;
        } else if (m->contact[i]) {
            m->off_since[i] = t;
        }
    }
    fw_update_outputs(m);
}
