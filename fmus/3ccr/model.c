/* Three-Compartment Controller model with rest recovery (3CC-r): Xia & Frey-Law 2008, Frey-Law et al. 2012
 * (region presets), Looft et al. 2018 (rest multiplier r). States: active MA, resting MR, fatigued MF. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "shell.h"

#define ENDURANCE_UNBOUNDED 1.0e9
/* Internal RK4 substeps with rate * dt <= 0.5 (rate = the fastest of LD, LR, F + R): inside RK4's stability
 * region with a positive amplification factor (0.61 at z = -0.5), so the states stay in [0, 1] and the
 * solution does not depend on the communication step beyond ~1e-7 in MF. */
#define RATE_TIMES_DT 0.5

/* Frey-Law 2012 Table 1 (F, R in 1/s); r from Looft 2018 / Looft & Frey-Law 2020 (trunk: no published r). */
typedef struct {
    double F, R, r;
    const char *name; /* the item of the Region enumeration */
} Preset;
static const Preset presets[] = {
    /* 0: the F, R, r parameters */ {0.0, 0.0, 0.0, "custom"},
    {0.01820, 0.00168, 15.0, "shoulder"},
    {0.00912, 0.00094, 15.0, "elbow"},
    {0.00980, 0.00064, 30.0, "grip"},
    {0.00755, 0.00075, 15.0, "trunk"},
    {0.01500, 0.00149, 15.0, "knee"},
    {0.00589, 0.00058, 15.0, "ankle"},
    {0.00970, 0.00091, 15.0, "general"},
};
#define N_REGIONS ((int)(sizeof presets / sizeof presets[0]))

const VarInfo model_vars[N_VARS] = {
    [VR_time] = {"time", T_FLOAT, C_INDEPENDENT, -INFINITY, INFINITY},
    [VR_TL] = {"TL", T_FLOAT, C_INPUT, 0.0, 1.0},
    [VR_rest] = {"rest", T_BOOL, C_INPUT, 0.0, 1.0},
    [VR_fatigue] = {"fatigue", T_FLOAT, C_OUTPUT, 0.0, 1.0},
    [VR_residual_capacity] = {"residual_capacity", T_FLOAT, C_OUTPUT, 0.0, 1.0},
    [VR_failure] = {"failure", T_BOOL, C_OUTPUT, 0.0, 1.0},
    [VR_endurance_time_remaining] = {"endurance_time_remaining", T_FLOAT, C_OUTPUT, 0.0, INFINITY},
    [VR_MA] = {"MA", T_FLOAT, C_OUTPUT, 0.0, 1.0},
    [VR_MR] = {"MR", T_FLOAT, C_OUTPUT, 0.0, 1.0},
    [VR_MF] = {"MF", T_FLOAT, C_OUTPUT, 0.0, 1.0},
    [VR_region] = {"region", T_ENUM, C_PARAMETER, 0.0, N_REGIONS - 1},
    [VR_F] = {"F", T_FLOAT, C_PARAMETER, 0.0, INFINITY},
    [VR_R] = {"R", T_FLOAT, C_PARAMETER, 0.0, INFINITY},
    [VR_r] = {"r", T_FLOAT, C_PARAMETER, 0.0, INFINITY},
    [VR_LD] = {"LD", T_FLOAT, C_PARAMETER, 0.0, INFINITY},
    [VR_LR] = {"LR", T_FLOAT, C_PARAMETER, 0.0, INFINITY},
    [VR_MF_start] = {"MF_start", T_FLOAT, C_PARAMETER, 0.0, 1.0},
    [VR_fatigue_offset] = {"fatigue_offset", T_FLOAT, C_PARAMETER, 0.0, 1.0},
    [VR_rest_threshold] = {"rest_threshold", T_FLOAT, C_PARAMETER, 0.0, 1.0},
    [VR_F_effective] = {"F_effective", T_FLOAT, C_CALCULATED, 0.0, INFINITY},
    [VR_R_effective] = {"R_effective", T_FLOAT, C_CALCULATED, 0.0, INFINITY},
    [VR_r_effective] = {"r_effective", T_FLOAT, C_CALCULATED, 0.0, INFINITY},
    [VR_rate_scale] = {"rate_scale", T_FLOAT, C_PARAMETER, 0.0, INFINITY},
    [VR_der_MA] = {"der(MA)", T_FLOAT, C_LOCAL, -INFINITY, INFINITY},
    [VR_der_MF] = {"der(MF)", T_FLOAT, C_LOCAL, -INFINITY, INFINITY},
};

const unsigned model_states[N_STATES] = {VR_MA, VR_MF};
const unsigned model_derivatives[N_STATES] = {VR_der_MA, VR_der_MF};

void model_set_defaults(double v[N_VARS]) {
    for (int i = 0; i < N_VARS; i++) v[i] = 0.0;
    v[VR_region] = 7; /* general */
    v[VR_F] = presets[7].F;
    v[VR_R] = presets[7].R;
    v[VR_r] = presets[7].r;
    v[VR_LD] = 10.0;
    v[VR_LR] = 10.0;
    v[VR_MR] = 1.0;
    v[VR_rate_scale] = 1.0;
}

static int resting(const double v[N_VARS]) { return v[VR_rest] != 0.0 || v[VR_TL] <= v[VR_rest_threshold]; }

/* The controller C(t): recruits resting units toward the target load, relaxes active units above it. */
static double controller(double TL, double MA, double MR, double LD, double LR) {
    if (MA < TL) return MR > TL - MA ? LD * (TL - MA) : LD * MR;
    return LR * (TL - MA);
}

typedef struct {
    double TL, F, Rr, LD, LR;
} Rates;

/* MR is carried as 1 - MA - MF, so MA + MR + MF = 1 holds to rounding at every step. */
static void rhs(const Rates *p, double MA, double MF, double *dMA, double *dMF) {
    double C = controller(p->TL, MA, 1.0 - MA - MF, p->LD, p->LR);
    *dMA = C - p->F * MA;
    *dMF = p->F * MA - p->Rr * MF;
}

static void outputs(double v[N_VARS]) {
    double MF = v[VR_MF], TL = resting(v) ? 0.0 : v[VR_TL];
    double F = v[VR_F_effective], R = v[VR_R_effective];
    double rc = 1.0 - MF;
    v[VR_MR] = 1.0 - v[VR_MA] - MF;
    v[VR_residual_capacity] = rc;
    v[VR_fatigue] = v[VR_fatigue_offset] + (1.0 - v[VR_fatigue_offset]) * MF;
    v[VR_failure] = rc < TL;
    /* Endurance left at the current load, from the fast-controller limit (MA = TL):
     * MF(t) = MFss + (MF - MFss) exp(-R t) reaches 1 - TL when TL > R / (F + R). */
    if (rc < TL) {
        v[VR_endurance_time_remaining] = 0.0;
    } else {
        double MFss = R > 0.0 ? F * TL / R : INFINITY;
        if (TL <= 0.0 || MFss <= 1.0 - TL)
            v[VR_endurance_time_remaining] = ENDURANCE_UNBOUNDED;
        else if (R > 0.0)
            v[VR_endurance_time_remaining] = -log((1.0 - TL - MFss) / (MF - MFss)) / R;
        else
            v[VR_endurance_time_remaining] = (1.0 - TL - MF) / (F * TL);
    }
}

/* A preset overrides F, R and r: setting them without region = custom changes nothing, so say so. */
static void warn_overridden(const bool set[N_VARS], int region, char *warning, size_t size) {
    static const struct {
        unsigned vr;
        const char *name;
    } custom[] = {{VR_F, "F"}, {VR_R, "R"}, {VR_r, "r"}};
    char names[16] = "";
    for (size_t i = 0; i < sizeof custom / sizeof custom[0]; i++)
        if (set[custom[i].vr])
            snprintf(names + strlen(names), sizeof names - strlen(names), "%s%s", names[0] ? ", " : "",
                     custom[i].name);
    if (region == 0 || !names[0]) return;
    snprintf(warning, size, "%s set but ignored: region = %s uses its preset F, R, r; set region = custom to use "
             "the values given", names, presets[region].name);
}

const char *model_initialize(double v[N_VARS], const bool set[N_VARS], char *warning, size_t size) {
    int region = (int)v[VR_region];
    const Preset *p = region == 0 ? &(Preset){v[VR_F], v[VR_R], v[VR_r], "custom"} : &presets[region];
    if (!(p->F > 0.0)) return "F must be > 0";
    if (!(p->R > 0.0)) return "R must be > 0";
    if (!(p->r >= 1.0)) return "r must be >= 1 (rest cannot slow recovery)";
    if (!(v[VR_LD] > 0.0) || !(v[VR_LR] > 0.0)) return "LD and LR must be > 0";
    if (!(v[VR_fatigue_offset] < 1.0)) return "fatigue_offset must be < 1";
    if (!(v[VR_rate_scale] > 0.0)) return "rate_scale must be > 0";
    /* rate_scale (a sensitivity knob, 1 by default) scales the fatigue rate F only, not recovery. */
    v[VR_F_effective] = v[VR_rate_scale] * p->F;
    v[VR_R_effective] = p->R;
    v[VR_r_effective] = p->r;
    v[VR_MA] = 0.0;
    v[VR_MF] = v[VR_MF_start];
    outputs(v);
    warn_overridden(set, region, warning, size);
    return NULL;
}

static Rates rates(const double v[N_VARS]) {
    int rest = resting(v);
    return (Rates){rest ? 0.0 : v[VR_TL], v[VR_F_effective], v[VR_R_effective] * (rest ? v[VR_r_effective] : 1.0),
                   v[VR_LD], v[VR_LR]};
}

void model_evaluate(double v[N_VARS]) {
    Rates p = rates(v);
    rhs(&p, v[VR_MA], v[VR_MF], &v[VR_der_MA], &v[VR_der_MF]);
    outputs(v);
}

const char *model_do_step(double v[N_VARS], double h) {
    Rates p = rates(v);
    double fastest = fmax(fmax(p.LD, p.LR), p.F + p.Rr);
    double n = ceil(h * fastest / RATE_TIMES_DT - 1e-9);
    if (n < 1.0) n = 1.0;
    if (n > 1e8) return "communication step too long for the internal substeps";
    double dt = h / n, MA = v[VR_MA], MF = v[VR_MF];
    for (long i = 0; i < (long)n; i++) {
        double a1, f1, a2, f2, a3, f3, a4, f4;
        rhs(&p, MA, MF, &a1, &f1);
        rhs(&p, MA + 0.5 * dt * a1, MF + 0.5 * dt * f1, &a2, &f2);
        rhs(&p, MA + 0.5 * dt * a2, MF + 0.5 * dt * f2, &a3, &f3);
        rhs(&p, MA + dt * a3, MF + dt * f3, &a4, &f4);
        MA += dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
        MF += dt / 6.0 * (f1 + 2.0 * f2 + 2.0 * f3 + f4);
    }
    v[VR_MA] = MA;
    v[VR_MF] = MF;
    outputs(v);
    return NULL;
}
