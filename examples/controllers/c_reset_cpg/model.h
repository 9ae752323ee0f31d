/* CResetCPG: a small phase-resetting CPG in C on the project's FMU framework (docs/writing-a-controller.md).
 *
 * Aoi, Yamashita & Tsuchiya, PRE 83, 061909 (2011), Sec. II B, the same small choices as the Python
 * tutorial controller (examples/controllers/py_reset_cpg.py): phases at omega = 2 pi/(T_sw + T_st)
 * (Eqs. 2, 3) coupled left-right (Eqs. 6, 9), phase resetting at touchdown (Eq. 7), a half-sine swing
 * arc, a late foot going straight down, a straight stance line from the landing point to the PEP,
 * 2-link inverse kinematics. Limbs i = 0..3 are the paper's 1..4 (RF, LF, RH, LH); SI units, rad.
 *
 * The framework (controllers/src/fmi2_framework.c) reaches this struct only through the variable
 * table generated from variables.py and through the five functions of fw_model.h.
 */
#ifndef C_RESET_CPG_MODEL_H
#define C_RESET_CPG_MODEL_H

#define N_LIMBS 4

typedef struct {
    /* parameters */
    double T_sw, T_st;      /* s, Eq. 3 */
    double D;               /* m, AEP-PEP distance of the stance line */
    double ramp_time;       /* s, the AEP-PEP distance grows from 0 over it */
    double K_lr;            /* 1/s, K12 = K21 = K34 = K43 (Eq. 9) */
    double swing_height;    /* m */
    double hip_height;      /* m, depth of the stance line below the hip */
    double phi0[N_LIMBS];   /* rad, initial phases */
    /* inputs */
    int contact[N_LIMBS];
    /* outputs */
    double phase[N_LIMBS];          /* rad, [0, 2 pi) */
    double theta_ref[N_LIMBS][2];   /* rad, hip and knee targets (Eq. 4) */
    int landings[N_LIMBS];          /* phase resets (Eq. 7) */
    /* state */
    double phi[N_LIMBS];            /* rad; in a late descent it runs past phi_AEP */
    int mode[N_LIMBS];              /* 0 swing, 1 late, 2 stance */
    double lp_x[N_LIMBS], lp_z[N_LIMBS]; /* m, landing point of the current stance */
    double off_since[N_LIMBS];      /* s, since when the contact has been false in this swing */
    long long n;                    /* steps since initialization */
    double h;                       /* s, the communication step */
} CResetCPG;

#define FW_MODEL CResetCPG /* the framework's model type (fw_model.h) */

#endif
