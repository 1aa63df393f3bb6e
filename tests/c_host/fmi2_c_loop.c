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
 * binaries of the standalone FMUs. */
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
    f->step = (fmi2DoStepTYPE *)LIB_SYM(h, "fmi2DoStep");
    f->enter = (fmi2EnterInitializationModeTYPE *)LIB_SYM(h, "fmi2EnterInitializationMode");
    f->leave = (fmi2ExitInitializationModeTYPE *)LIB_SYM(h, "fmi2ExitInitializationMode");
    f->c = instantiate(name, fmi2CoSimulation, guid, uri, &cb, fmi2False, fmi2False);
    return f->c && setup(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0) <= fmi2Warning
           && f->enter(f->c) <= fmi2Warning;
}

typedef struct { char kind; fmi2ValueReference from, to; double value; } Link;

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
    fmi2ValueReference record = (fmi2ValueReference)strtoul(argv[9], NULL, 10);
    int n = argc - 10;
    Link *links = calloc((size_t)n, sizeof *links);
    for (int i = 0; i < n; i++) {
        const char *a = argv[10 + i];
        char *end;
        if (a[0] == 'c' && a[1] == '=') {
            links[i] = (Link){'=', 0, (fmi2ValueReference)strtoul(a + 2, &end, 10), 0.0};
            links[i].value = atof(end + 1);
        } else {
            links[i].kind = a[0];                 /* 'p': plant -> controller, 'c': controller -> plant */
            links[i].from = (fmi2ValueReference)strtoul(a + 3, &end, 10);
            links[i].to = (fmi2ValueReference)strtoul(end + 1, NULL, 10);
        }
    }
    if (!exchange(&plant, &ctrl, links, n) || !exchange(&plant, &ctrl, links, n)
        || plant.leave(plant.c) > fmi2Warning || ctrl.leave(ctrl.c) > fmi2Warning) {
        printf("initialization failed\n");
        return 5;
    }
    for (int k = 0; k <= steps; k++) {
        double t = k * h, x = 0.0;
        if (!exchange(&plant, &ctrl, links, n) || plant.get(plant.c, &record, 1, &x) > fmi2Warning) {
            printf("exchange failed at %g\n", t);
            return 6;
        }
        printf("%.17g\n", x);
        if (k == steps) break;
        if (plant.step(plant.c, t, h, fmi2True) > fmi2Warning || ctrl.step(ctrl.c, t, h, fmi2True) > fmi2Warning) {
            printf("doStep failed at %g\n", t);
            return 6;
        }
    }
    printf("done\n");
    return 0;
}
