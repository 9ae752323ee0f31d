/* Phase-resetting CPG of Aoi, Yamashita & Tsuchiya, PRE 83, 061909 (2011), Sec. II B.
 *
 * Pure model code: no FMI types. fmi2_framework.c reaches the fields below through
 * the generated value-reference table (config.h, generated from variables.py).
 * Limbs i = 0..3 are the paper's limbs 1..4 (RF, LF, RH, LH). Units: SI, angles in rad.
 */
#ifndef CPG_MODEL_H
#define CPG_MODEL_H

#include <stddef.h>

#define CPG_N_LIMBS 4
#define CPG_PI 3.14159265358979323846
#define CPG_TWO_PI (2.0 * CPG_PI)

typedef enum { CPG_STANCE = 0, CPG_SWING = 1, CPG_LATE = 2 } CPGMode;
typedef enum { CPG_LP_COMMANDED = 0, CPG_LP_MEASURED = 1 } CPGLandingPosition;
typedef enum { CPG_LATE_VERTICAL = 0, CPG_LATE_CLOSED_CURVE = 1, CPG_LATE_HOLD = 2 } CPGLateFoot;

typedef struct {
    /* tunable */
    double T_sw, T_st;                 /* s, Eq. 3 */
    double D;                          /* m, AEP-PEP distance */
    double K[CPG_N_LIMBS][CPG_N_LIMBS];     /* 1/s, Eq. 6 */
    double Delta[CPG_N_LIMBS][CPG_N_LIMBS]; /* rad, Eqs. 6, 9 */
    double clamp_gain;                 /* 1/s, clamp terms of Eq. 6 on the pairs 1-3, 2-4 (0 = none) */
    double clamp_delta_13;             /* rad, the Delta_13 = Delta_24 the clamp holds */
    double ramp_time;                  /* s */
    double swing_height, hip_height, x_offset; /* m */
    double x_offset_fore, x_offset_hind; /* m, added to x_offset for limbs 1, 2 and 3, 4 */
    double descent_rate;               /* m/s */
    double debounce_time;              /* s */
    double arm_fraction;               /* 1 */
    /* structural choices the paper leaves unstated (docs/cpg.md, "Unstated structure") */
    int landing_position;              /* LP of the stance line: 0 the commanded tip, 1 the measured tip */
    int late_foot;                     /* a swing past the AEP: 0 vertical descent, 1 the closed curve's lower
                                        * arc back to the PEP, 2 held at the AEP */
    /* fixed */
    double phi0[CPG_N_LIMBS];          /* rad */
    double l1, l2;                     /* m */
    double reach_fraction;             /* 1 */
    double internal_step;              /* s, 0 = communication step */
    int knee_dir_fore, knee_dir_hind;  /* +1 knee forward (theta2 > 0), -1 backward */
    /* KuramotoCPG only (zero, i.e. unused, in PhaseResetCPG) */
    int gait;                          /* 0: Delta as set; 1 walk, 2 trot, 3 pace preset */
    double K_all;                      /* 1/s, K_ij for every pair i != j when all_pairs */
    /* structure: set by fmi2_framework.c from config.h, not FMU variables */
    int reset_enabled;                 /* 1: Eq. 7 phase resetting at landing; 0: none */
    int all_pairs;                     /* 1: K_ij = K_all (i != j) and Delta* from gait */
} CPGParameters;

typedef struct {
    int contact[CPG_N_LIMBS];          /* boolean */
    double theta[CPG_N_LIMBS][2];      /* rad, measured joint angles (used with landing_position = 1) */
} CPGInputs;

typedef struct {
    double phase[CPG_N_LIMBS];         /* rad, in [0, 2pi) */
    double theta_ref[CPG_N_LIMBS][2];  /* rad */
    double tip_x[CPG_N_LIMBS], tip_z[CPG_N_LIMBS]; /* m, relative to the hip */
    double phi_land[CPG_N_LIMBS];      /* rad */
    double D_eff;                      /* m */
    int stance[CPG_N_LIMBS];           /* boolean */
    int mode[CPG_N_LIMBS];             /* CPGMode */
    int landings[CPG_N_LIMBS];
} CPGOutputs;

typedef struct {
    /* Mode-local phase: wrapped to [0, 2pi) only when stance ends at 2pi, so that
     * swing progress and late descent are read without wrap ambiguity. The output
     * phase is this value wrapped with fmod. */
    double phi[CPG_N_LIMBS];
    int mode[CPG_N_LIMBS];
    double lp_x[CPG_N_LIMBS], lp_z[CPG_N_LIMBS]; /* m, landing point LP of the current stance */
    double phi_start[CPG_N_LIMBS];     /* rad, phase at which the current stance began */
    double t_last_touch[CPG_N_LIMBS];  /* s, last contact sample (or swing entry) in this swing */
    int armed[CPG_N_LIMBS];            /* a landing may count (see docs/cpg.md) */
    long long n;                       /* steps of size h since t_base */
    double h;                          /* s, current communication step (0 = none yet) */
    double t_base;                     /* s, elapsed time when h last changed */
} CPGState;

typedef struct {
    CPGParameters par;
    CPGInputs in;
    CPGOutputs out;
    CPGState st;
} CPGModel;

/* 0 if the parameters are usable; otherwise writes a message naming the offending
 * parameter into msg and returns nonzero. */
int cpg_check_parameters(const CPGParameters *p, char *msg, size_t msg_len);

/* State at t = 0 from phi0 (phi0 >= phi_AEP: stance with LP = AEP, else swing). */
void cpg_initialize(CPGModel *m);

/* One communication step t_n -> t_n + h (order: integrate, crossings, landings, targets). */
void cpg_do_step(CPGModel *m, double h);

/* Recompute the outputs from the current state (after a tunable parameter changed). */
void cpg_update_outputs(CPGModel *m);

/* Elapsed time since initialization, s: t_base + n h. */
double cpg_elapsed(const CPGModel *m);

double cpg_omega(const CPGParameters *p);   /* Eq. 3 */

/* the framework's model API (fw_model.h) is implemented for this type */
#define FW_MODEL CPGModel
double cpg_phi_aep(const CPGParameters *p); /* 2pi(1 - beta), Eq. 3 */

#endif
