/* Steps many Co-Simulation FMU instances over a span of communication steps in one call, without a Python
 * round trip per step (the co-simulation's event engine, fmus/span.py). Per step and instance it does what
 * FatigueUnit.step does: doStep(t, h), t += h, read the fatigue output, check its status and range; per human
 * it takes the largest output of its instances (the scalar the semaphore uses) and stops after the first step
 * at which a human's semaphore colour changes. Instances of any FMU go through it: the FMI functions are
 * called through the pointers the caller resolved from each FMU's own binary. */
#include <stdbool.h>
#include <stddef.h>

typedef int (*DoStep2)(void *c, double t, double h, int no_set_prior);
typedef int (*DoStep3)(void *c, double t, double h, bool no_set_prior, bool *event, bool *terminate, bool *early,
                       double *last);
typedef int (*GetReal2)(void *c, const unsigned int *vr, size_t nvr, double *values);
typedef int (*GetFloat64)(void *c, const unsigned int *vr, size_t nvr, double *values, size_t n_values);

enum { FAIL_NONE = 0, FAIL_STEP_STATUS = 1, FAIL_STEP_EARLY = 2, FAIL_GET_STATUS = 3, FAIL_RANGE = 4 };
#define OK_OR_WARNING 1

static int colour(double f, double green_max, double red_min) {
    return f <= green_max ? 0 : (f >= red_min ? 2 : 1);
}

/* Returns the number of steps done (at most max_steps; the last one is the step of a colour change, if any).
 * On a failure, failure[] = {step, unit, kind, status} and the steps before it are done; out[step][unit] holds
 * the failing value for FAIL_RANGE. */
int step_span(int n_units, void *const *components, const int *fmi, void *const *do_step, void *const *get,
              const unsigned int *fatigue_vr, double *times, double h, int max_steps, const int *human_of,
              int n_humans, double green_max, double red_min, const int *colours, double *out, double *scratch,
              int *failure) {
    failure[2] = FAIL_NONE;
    for (int s = 0; s < max_steps; ++s) {
        double *row = out + (size_t)s * (size_t)n_units;
        for (int u = 0; u < n_units; ++u) {
            int status;
            if (fmi[u] == 2) {
                status = ((DoStep2)do_step[u])(components[u], times[u], h, 0);
            } else {
                bool event = false, terminate = false, early = false;
                double last = 0.0;
                status = ((DoStep3)do_step[u])(components[u], times[u], h, false, &event, &terminate, &early, &last);
                if (status <= OK_OR_WARNING && (terminate || early)) {
                    failure[0] = s, failure[1] = u, failure[2] = FAIL_STEP_EARLY, failure[3] = status;
                    return s;
                }
            }
            if (status > OK_OR_WARNING) {
                failure[0] = s, failure[1] = u, failure[2] = FAIL_STEP_STATUS, failure[3] = status;
                return s;
            }
            times[u] += h;
            double value = 0.0;
            status = fmi[u] == 2 ? ((GetReal2)get[u])(components[u], &fatigue_vr[u], 1, &value)
                                 : ((GetFloat64)get[u])(components[u], &fatigue_vr[u], 1, &value, 1);
            if (status > OK_OR_WARNING) {
                failure[0] = s, failure[1] = u, failure[2] = FAIL_GET_STATUS, failure[3] = status;
                return s;
            }
            row[u] = value;
            if (!(value >= 0.0 && value <= 1.0)) { /* NaN fails too */
                failure[0] = s, failure[1] = u, failure[2] = FAIL_RANGE, failure[3] = 0;
                return s;
            }
        }
        for (int k = 0; k < n_humans; ++k)
            scratch[k] = -1.0;
        for (int u = 0; u < n_units; ++u) /* Python's max over the human's units: a later one wins if larger */
            if (row[u] > scratch[human_of[u]])
                scratch[human_of[u]] = row[u];
        for (int k = 0; k < n_humans; ++k)
            if (colour(scratch[k], green_max, red_min) != colours[k])
                return s + 1;
    }
    return max_steps;
}

typedef int (*SetReal2)(void *c, const unsigned int *vr, size_t nvr, const double *values);
typedef int (*SetFloat64)(void *c, const unsigned int *vr, size_t nvr, const double *values, size_t n_values);
typedef int (*SetBoolean2)(void *c, const unsigned int *vr, size_t nvr, const int *values);
typedef int (*SetBoolean3)(void *c, const unsigned int *vr, size_t nvr, const bool *values, size_t n_values);
typedef int (*SetState)(void *c, void *state);

enum { FAIL_SET_STATE = 5, FAIL_SET_INPUT = 6 };

/* One look-ahead step of dt from t: doStep, then the fatigue output read into *value. Returns FAIL_NONE or the
 * failure's kind, with its status in *status. */
static int look_step(void *c, int fmi, void *do_step, void *get, unsigned int fatigue_vr, double t, double dt,
                     double *value, int *status) {
    if (fmi == 2) {
        *status = ((DoStep2)do_step)(c, t, dt, 0);
    } else {
        bool event = false, terminate = false, early = false;
        double last = 0.0;
        *status = ((DoStep3)do_step)(c, t, dt, false, &event, &terminate, &early, &last);
        if (*status <= OK_OR_WARNING && (terminate || early))
            return FAIL_STEP_EARLY;
    }
    if (*status > OK_OR_WARNING)
        return FAIL_STEP_STATUS;
    *value = 0.0;
    *status = fmi == 2 ? ((GetReal2)get)(c, &fatigue_vr, 1, value) : ((GetFloat64)get)(c, &fatigue_vr, 1, value, 1);
    if (*status > OK_OR_WARNING)
        return FAIL_GET_STATUS;
    if (!(*value >= 0.0 && *value <= 1.0)) {
        *status = 0;
        return FAIL_RANGE;
    }
    return FAIL_NONE;
}

/* The fatigue shield's look-ahead (fmus/peaks.py): for each plan of (load, duration) segments, from the FMU
 * state `state` at time t0, step the unit at h (a segment's last step takes what is left of it) and record the
 * largest fatigue output seen after any step in peaks[plan]. Then the unit rests (load 0) at h for as long as
 * its output still rises, at most tail_max_steps steps: the after-work rise of any FMU, however long it lasts
 * (tail_open[plan] = 1 if the output still rose at the last of them). The rest starts from the output at the
 * plan's end (for an empty plan, the current one). Before each plan the state is set again and, when set_bool
 * is given, the rest flag cleared (the plan's walking is rest by its zero load). The caller saves the state
 * before and restores it after. Returns the number of plans done; on a failure failure[] = {plan, -1, kind,
 * status} and peaks[plan] holds the failing value for FAIL_RANGE. */
int peak_plans(void *c, int fmi, void *do_step, void *get, void *set_real, void *set_bool, void *set_state,
               void *state, unsigned int fatigue_vr, unsigned int load_vr, unsigned int rest_vr, double t0,
               double h, int n_plans, const int *ptr, const double *loads, const double *durations,
               int tail_max_steps, double *peaks, int *tail_open, int *failure) {
    failure[2] = FAIL_NONE;
    const double zero = 0.0;
    for (int p = 0; p < n_plans; ++p) {
        int status = ((SetState)set_state)(c, state);
        if (status > OK_OR_WARNING) {
            failure[0] = p, failure[1] = -1, failure[2] = FAIL_SET_STATE, failure[3] = status;
            return p;
        }
        if (set_bool != NULL) {
            const int no2 = 0;
            const bool no3 = false;
            status = fmi == 2 ? ((SetBoolean2)set_bool)(c, &rest_vr, 1, &no2)
                              : ((SetBoolean3)set_bool)(c, &rest_vr, 1, &no3, 1);
            if (status > OK_OR_WARNING) {
                failure[0] = p, failure[1] = -1, failure[2] = FAIL_SET_INPUT, failure[3] = status;
                return p;
            }
        }
        double t = t0, peak = -1.0, value = 0.0;
        status = fmi == 2 ? ((GetReal2)get)(c, &fatigue_vr, 1, &value) : ((GetFloat64)get)(c, &fatigue_vr, 1, &value, 1);
        if (status > OK_OR_WARNING) {
            failure[0] = p, failure[1] = -1, failure[2] = FAIL_GET_STATUS, failure[3] = status;
            return p;
        }
        for (int s = ptr[p]; s <= ptr[p + 1]; ++s) {
            const int tail = s == ptr[p + 1];
            status = fmi == 2 ? ((SetReal2)set_real)(c, &load_vr, 1, tail ? &zero : &loads[s])
                              : ((SetFloat64)set_real)(c, &load_vr, 1, tail ? &zero : &loads[s], 1);
            if (status > OK_OR_WARNING) {
                failure[0] = p, failure[1] = -1, failure[2] = FAIL_SET_INPUT, failure[3] = status;
                return p;
            }
            if (tail) {
                int k = 0;
                double before = value;
                tail_open[p] = 0;
                for (; k < tail_max_steps; ++k) {
                    const int kind = look_step(c, fmi, do_step, get, fatigue_vr, t, h, &value, &status);
                    if (kind != FAIL_NONE) {
                        if (kind == FAIL_RANGE)
                            peaks[p] = value;
                        failure[0] = p, failure[1] = -1, failure[2] = kind, failure[3] = status;
                        return p;
                    }
                    t += h;
                    if (value > peak)
                        peak = value;
                    if (!(value > before))
                        break;
                    before = value;
                }
                if (k == tail_max_steps && tail_max_steps > 0)
                    tail_open[p] = 1;
                break;
            }
            double left = durations[s];
            while (left > 0.0) {
                /* a remainder within a millionth of a step is taken with the step, not as a step of its own */
                double dt = left <= h * (1.0 + 1e-6) ? left : h;
                const int kind = look_step(c, fmi, do_step, get, fatigue_vr, t, dt, &value, &status);
                if (kind != FAIL_NONE) {
                    if (kind == FAIL_RANGE)
                        peaks[p] = value;
                    failure[0] = p, failure[1] = -1, failure[2] = kind, failure[3] = status;
                    return p;
                }
                t += dt;
                left -= dt;
                if (value > peak)
                    peak = value;
            }
        }
        peaks[p] = peak;
    }
    return n_plans;
}
