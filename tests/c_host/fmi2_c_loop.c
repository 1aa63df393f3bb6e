/* The closed loop (plant and controller FMUs) run by a C master with no Python in it, in
 * the fmpy master's order, for tests/test_c_host.py.
 *
 *   fmi2_c_loop PLANT_LIB GUID URI  CONTROLLER_LIB GUID URI  STEPS STEP  RECORD_VR  LINK ...
 *
 * LINK: "pc:OUT:IN" plant output -> controller input, "cp:OUT:IN" controller output ->
 * plant input, "c=IN:VALUE" a constant controller input (Real value references).  Per
 * communication point: plant outputs to the controller, constants, controller outputs to
 * the plant, print the plant's RECORD_VR, then doStep plant, doStep controller.  Twice in
 * initialization mode too, as the fmpy master does.  Prints one value per line, "done".
 * Builds for Linux (dlopen) and, with mingw-w64, for Windows (LoadLibrary), to run the win64
 * binaries of the standalone FMUs.
 *
 * More LINKs, for tests/test_standalone_targets.py:
 *   "pr=VR:VALUE", "pb=VR:VALUE", "pi=VR:VALUE"  a plant parameter (Real, Boolean, Integer),
 *   "cr=VR:VALUE", "cb=VR:VALUE", "ci=VR:VALUE"  a controller parameter, each set in
 *       initialization mode right after fmi2EnterInitializationMode, as the fmpy master does;
 *   "r=XD:XD_DOT:XD_DDOT:START:END:SPEED:T_START"  the controller inputs of a ramp-and-hold
 *       reference (trajectory.RampHold, its time rounded to 1 ns) instead of constants.
 * RECORD_VR may be a comma-separated list of plant Real value references: each line then
 * holds their values, space-separated. */
#if defined(_WIN32)
#define __USE_MINGW_ANSI_STDIO 1       /* C99 printf: %.17g round-trips as on Linux */
#include <windows.h>
#define LIB_OPEN(path) ((void *)LoadLibraryA(path))
#define LIB_SYM(h, name) ((void *)GetProcAddress((HMODULE)(h), name))
#else
#include <dlfcn.h>
#define LIB_OPEN(path) dlopen(path, RTLD_NOW | RTLD_LOCAL)
#define LIB_SYM(h, name) dlsym(h, name)
#endif
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"

typedef struct {
    fmi2Component c;
    fmi2SetRealTYPE *set;
    fmi2GetRealTYPE *get;
    fmi2SetIntegerTYPE *set_int;
    fmi2SetBooleanTYPE *set_bool;
    fmi2DoStepTYPE *step;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *leave;
} Fmu;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    if (status < fmi2Warning) return;
    va_list ap;
    va_start(ap, message);
    printf("log %s %d: ", name, (int)status);
    vprintf(message, ap);
    printf("\n");
    va_end(ap);
}

static int open_fmu(Fmu *f, const char *lib, const char *guid, const char *uri, const char *name)
{
    static fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    void *h = LIB_OPEN(lib);
    if (!h) { printf("could not load %s\n", lib); return 0; }
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)LIB_SYM(h, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)LIB_SYM(h, "fmi2SetupExperiment");
    f->set = (fmi2SetRealTYPE *)LIB_SYM(h, "fmi2SetReal");
    f->get = (fmi2GetRealTYPE *)LIB_SYM(h, "fmi2GetReal");
    f->set_int = (fmi2SetIntegerTYPE *)LIB_SYM(h, "fmi2SetInteger");
    f->set_bool = (fmi2SetBooleanTYPE *)LIB_SYM(h, "fmi2SetBoolean");
    f->step = (fmi2DoStepTYPE *)LIB_SYM(h, "fmi2DoStep");
    f->enter = (fmi2EnterInitializationModeTYPE *)LIB_SYM(h, "fmi2EnterInitializationMode");
    f->leave = (fmi2ExitInitializationModeTYPE *)LIB_SYM(h, "fmi2ExitInitializationMode");
    f->c = instantiate(name, fmi2CoSimulation, guid, uri, &cb, fmi2False, fmi2False);
    return f->c && setup(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0) <= fmi2Warning
           && f->enter(f->c) <= fmi2Warning;
}

typedef struct { char kind; fmi2ValueReference from, to; double value; } Link;
typedef struct { char fmu, type; fmi2ValueReference vr; double value; } Parameter;
typedef struct { int on; fmi2ValueReference vr[3]; double start, end, speed, t_start; } Ramp;

static int set_parameter(Fmu *f, const Parameter *p)
{
    if (p->type == 'b') {
        fmi2Boolean b = p->value != 0.0;
        return f->set_bool(f->c, &p->vr, 1, &b) <= fmi2Warning;
    }
    if (p->type == 'i') {
        fmi2Integer i = (fmi2Integer)p->value;
        return f->set_int(f->c, &p->vr, 1, &i) <= fmi2Warning;
    }
    return f->set(f->c, &p->vr, 1, &p->value) <= fmi2Warning;
}

/* trajectory.RampHold at t, t rounded to 1 ns (as round(t, 9) for times near a 1 ns grid);
 * no libm, so the host links without -lm */
static int set_ramp(Fmu *ctrl, const Ramp *r, double t)
{
    double v[3] = {r->start, 0.0, 0.0};
    double t_ramp = (r->end >= r->start ? r->end - r->start : r->start - r->end) / r->speed, direction = r->end >= r->start ? 1.0 : -1.0;
    if (!r->on) return 1;
    t = (double)(long long)(t * 1e9 + 0.5) / 1e9;    /* t >= 0, near a whole number of ns */
    if (t >= r->t_start + t_ramp) v[0] = r->end;
    else if (t > r->t_start) {
        v[0] = r->start + direction * r->speed * (t - r->t_start);
        v[1] = direction * r->speed;
    }
    return ctrl->set(ctrl->c, r->vr, 3, v) <= fmi2Warning;
}

static int exchange(Fmu *plant, Fmu *ctrl, const Link *links, int n)
{
    for (int pass = 0; pass < 3; pass++) {      /* plant -> controller, constants, controller -> plant */
        for (int i = 0; i < n; i++) {
            const Link *l = &links[i];
            double v = l->value;
            if (pass == 0 && l->kind == 'p') {
                if (plant->get(plant->c, &l->from, 1, &v) > fmi2Warning
                    || ctrl->set(ctrl->c, &l->to, 1, &v) > fmi2Warning) return 0;
            } else if (pass == 1 && l->kind == '=') {
                if (ctrl->set(ctrl->c, &l->to, 1, &v) > fmi2Warning) return 0;
            } else if (pass == 2 && l->kind == 'c') {
                if (ctrl->get(ctrl->c, &l->from, 1, &v) > fmi2Warning
                    || plant->set(plant->c, &l->to, 1, &v) > fmi2Warning) return 0;
            }
        }
    }
    return 1;
}

int main(int argc, char **argv)
{
    if (argc < 11) return 2;
    Fmu plant, ctrl;
    if (!open_fmu(&plant, argv[1], argv[2], argv[3], "plant")
        || !open_fmu(&ctrl, argv[4], argv[5], argv[6], "controller")) { printf("start failed\n"); return 4; }
    int steps = atoi(argv[7]);
    double h = atof(argv[8]);
    fmi2ValueReference record[64];
    int n_record = 0;
    for (char *p = argv[9]; *p && n_record < 64; ) {
        record[n_record++] = (fmi2ValueReference)strtoul(p, &p, 10);
        if (*p == ',') p++;
    }
    int n = 0, n_par = 0;
    Link *links = calloc((size_t)argc, sizeof *links);
    Parameter *pars = calloc((size_t)argc, sizeof *pars);
    Ramp ramp = {0};
    for (int i = 10; i < argc; i++) {
        const char *a = argv[i];
        char *end;
        if (a[0] == 'r' && a[1] == '=') {
            ramp.on = 1;
            end = (char *)a + 2;
            for (int j = 0; j < 3; j++) ramp.vr[j] = (fmi2ValueReference)strtoul(end, &end, 10), end++;
            ramp.start = strtod(end, &end), end++;
            ramp.end = strtod(end, &end), end++;
            ramp.speed = strtod(end, &end), end++;
            ramp.t_start = strtod(end, &end);
        } else if ((a[0] == 'p' || a[0] == 'c') && a[1] && a[2] == '=') {
            pars[n_par] = (Parameter){a[0], a[1], (fmi2ValueReference)strtoul(a + 3, &end, 10), 0.0};
            pars[n_par++].value = strtod(end + 1, NULL);
        } else if (a[0] == 'c' && a[1] == '=') {
            links[n] = (Link){'=', 0, (fmi2ValueReference)strtoul(a + 2, &end, 10), 0.0};
            links[n++].value = atof(end + 1);
        } else {
            links[n].kind = a[0];                 /* 'p': plant -> controller, 'c': controller -> plant */
            links[n].from = (fmi2ValueReference)strtoul(a + 3, &end, 10);
            links[n++].to = (fmi2ValueReference)strtoul(end + 1, NULL, 10);
        }
    }
    for (int i = 0; i < n_par; i++)
        if (!set_parameter(pars[i].fmu == 'p' ? &plant : &ctrl, &pars[i])) {
            printf("parameter %c%c %u refused\n", pars[i].fmu, pars[i].type, (unsigned)pars[i].vr);
            return 5;
        }
    if (!set_ramp(&ctrl, &ramp, 0.0) || !exchange(&plant, &ctrl, links, n)
        || !set_ramp(&ctrl, &ramp, 0.0) || !exchange(&plant, &ctrl, links, n)
        || plant.leave(plant.c) > fmi2Warning || ctrl.leave(ctrl.c) > fmi2Warning) {
        printf("initialization failed\n");
        return 5;
    }
    for (int k = 0; k <= steps; k++) {
        double t = k * h, x[64];
        if (!set_ramp(&ctrl, &ramp, t) || !exchange(&plant, &ctrl, links, n)
            || plant.get(plant.c, record, (size_t)n_record, x) > fmi2Warning) {
            printf("exchange failed at %g\n", t);
            return 6;
        }
        for (int j = 0; j < n_record; j++) printf(j ? " %.17g" : "%.17g", x[j]);
        printf("\n");
        if (k == steps) break;
        if (plant.step(plant.c, t, h, fmi2True) > fmi2Warning || ctrl.step(ctrl.c, t, h, fmi2True) > fmi2Warning) {
            printf("doStep failed at %g\n", t);
            return 6;
        }
    }
    printf("done\n");
    return 0;
}
