/* An FMI 2.0 co-simulation FMU made to fail on purpose, for the tests of railrig's FMU plant.
 * Its outputs have the names of railrig's map (eight sensor channels, five truth channels) and
 * move a little; at `fault_time_s` it does what `fault` says:
 *   0 nothing, 1 doStep returns fmi2Error after logging why, 2 every output becomes NaN,
 *   3 doStep returns fmi2Discard with fmi2Terminated (the model ends the simulation),
 *   4 doStep never returns (a hang), 5 doStep writes through a null pointer (SIGSEGV),
 *   6 the same crash, but only once the front command leaves 0.6 A +- 0.05 (the passive law
 *     and the drivers' fail-safe command 0.6 A: any other law crashes it). */
#include <math.h>
#include <unistd.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef int fmi2Status;
typedef void (*Logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
typedef struct {
    Logger logger;
    void *(*allocate)(size_t, size_t);
    void (*free)(void *);
    void *step_finished;
    void *env;
} Callbacks;

typedef struct {
    Callbacks cb;
    int fault;
    double fault_time, time, inputs[2], out[40];
    int terminated;
} Model;

static void outputs(Model *m) {
    double t = m->time;
    for (int k = 0; k < 8; k++) m->out[k] = 0.01 * sin(6.283185307179586 * (1.0 + k) * t) + 1e-4 * m->inputs[k % 2];
    for (int k = 0; k < 5; k++) m->out[10 + k] = 0.02 * cos(6.283185307179586 * (0.5 + k) * t);
    if (m->fault == 2 && t >= m->fault_time)
        for (int k = 0; k < 40; k++) m->out[k] = NAN;
}

static double *value(Model *m, fmi2ValueReference vr) {
    if (vr == 2) return &m->fault_time;
    if (vr == 10 || vr == 11) return &m->inputs[vr - 10];
    if (vr >= 20 && vr < 28) return &m->out[vr - 20];
    if (vr >= 30 && vr < 35) return &m->out[10 + vr - 30];
    return NULL;
}

fmi2Component fmi2Instantiate(const char *name, int type, const char *guid, const char *res, const Callbacks *cb,
                              int visible, int logging) {
    (void)name; (void)res; (void)visible; (void)logging;
    if (type != 1 || strcmp(guid, "{railrig-faulty-fmu}") != 0) return NULL;
    Model *m = calloc(1, sizeof(Model));
    m->cb = *cb;
    m->fault_time = 0.05;
    return m;
}
fmi2Status fmi2SetupExperiment(fmi2Component c, int a, double b, double start, int d, double e) {
    (void)a; (void)b; (void)d; (void)e;
    ((Model *)c)->time = start;
    return 0;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return 0; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { outputs(c); return 0; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return 0; }
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference *vr, size_t n, const int *v) {
    for (size_t k = 0; k < n; k++) {
        if (vr[k] != 1) return 3;
        ((Model *)c)->fault = v[k];
    }
    return 0;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference *vr, size_t n, int *v) {
    for (size_t k = 0; k < n; k++) {
        if (vr[k] != 1) return 3;
        v[k] = ((Model *)c)->fault;
    }
    return 0;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference *vr, size_t n, const double *v) {
    for (size_t k = 0; k < n; k++) {
        double *p = value(c, vr[k]);
        if (!p) return 3;
        *p = v[k];
    }
    return 0;
}
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference *vr, size_t n, double *v) {
    for (size_t k = 0; k < n; k++) {
        double *p = value(c, vr[k]);
        if (!p) return 3;
        v[k] = *p;
    }
    return 0;
}
fmi2Status fmi2DoStep(fmi2Component c, double t, double h, int no_set) {
    (void)no_set;
    Model *m = c;
    if (m->fault == 1 && t >= m->fault_time) {
        m->cb.logger(m->cb.env, "faulty", 3, "logStatusError", "the solver did not converge at t = %g s", t);
        return 3;
    }
    if (m->fault == 4 && t >= m->fault_time)
        for (;;) pause();
    if ((m->fault == 5 && t >= m->fault_time) || (m->fault == 6 && t >= m->fault_time && fabs(m->inputs[0] - 0.6) > 0.05))
        *(volatile int *)0 = 1;
    if (m->fault == 3 && t >= m->fault_time) {
        m->terminated = 1;
        return 2;
    }
    m->time = t + h;
    outputs(m);
    return 0;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, int kind, int *v) {
    *v = kind == 3 && ((Model *)c)->terminated;
    return 0;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, int kind, double *v) {
    (void)kind;
    *v = ((Model *)c)->time;
    return 0;
}
