/* The master's stepping loop in C, for a planned exchange (harness/cosim/exchange.py).
 *
 * It runs exactly what master.run's Python loop runs, call for call and value for value:
 * at each communication point t_i = t0 + i h the exchange (copies of values between the
 * ports' own arrays, each port one fmi2Set or fmi2Get call), the late reads, one row of the
 * record, then fmi2DoStep of every FMU.  The FMI functions are the ones fmpy loaded (their
 * addresses); the value arrays are the Ports' ctypes arrays, so the Python side sees the
 * same values after the loop.  A call that returns a status above fmi2Warning stops the loop
 * and is reported (which call, the status, the step); Python raises the error.  Master-side
 * sources arrive as a table of their values at every point, computed before the loop.
 *
 * Compiled with -ffp-contract=off: t0 + i h must round as Python rounds it.
 */
#include <stddef.h>
#include <time.h>

typedef int (*Transfer)(void *component, const unsigned int *vr, size_t n, void *values);
typedef int (*DoStep)(void *component, double t, double h, int no_prior);

enum { KIND_REAL = 0, KIND_INT = 1 };            /* a value array of doubles or of ints */
enum { OP_FILL = 0, OP_XFER = 1 };

typedef struct {                   /* one fmi2Set or fmi2Get call of a port */
    void *fn, *component;
    const unsigned int *vr;
    size_t n;
    void *values;
} Xfer;

typedef struct {                   /* values[dst_index] = convert(source value) */
    void *dst;
    int dst_kind, to_bool;         /* to_bool: 1 if the value is nonzero, else 0 (FMI Boolean) */
    const void *src;               /* a port's values, or NULL: the source table's column */
    int src_kind;
    long src_index;
} Fill;

typedef struct {                   /* one recorded column */
    const void *src;               /* NULL: the source table's column src_index */
    int src_kind;
    long src_index;
} Column;

typedef struct {
    void *fn, *component;
} Step;

typedef struct {
    const int *ops;                /* the exchange: pairs (OP_FILL or OP_XFER, index) */
    long n_ops;
    const Fill *fills;
    const Xfer *xfers;             /* the exchange's and then the late reads' */
    const long *late;              /* indices into xfers of the late reads, in order */
    long n_late;
    const Column *columns;
    long n_columns;
    const Step *steps;             /* fmi2DoStep, FMU by FMU */
    long n_steps_fmu;
    const double *source;          /* the sources' values: a row per point */
    long source_width;
    double t0, h;
    long n_points;                 /* points 0 .. n_points - 1; no step after the last */
} Plan;

typedef struct {                   /* what stopped the loop */
    int what;                      /* 0 none, 1 an exchange call (index: its xfer), 2 a doStep (index: FMU) */
    long index;
    int status;
} Failure;

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double value_of(const void *src, int kind, long index, const double *source_row)
{
    if (!src) return source_row[index];
    return kind == KIND_REAL ? ((const double *)src)[index] : (double)((const int *)src)[index];
}

static void fill(const Fill *f, const double *source_row)
{
    if (f->to_bool) {
        double v = value_of(f->src, f->src_kind, f->src_index, source_row);
        ((int *)f->dst)[0] = v != 0.0 || v != v;   /* Python: 1 if x else 0 (NaN is true) */
        return;
    }
    if (f->dst_kind == KIND_REAL)
        ((double *)f->dst)[0] = value_of(f->src, f->src_kind, f->src_index, source_row);
    else                                           /* Integer from Integer or Boolean only */
        ((int *)f->dst)[0] = ((const int *)f->src)[f->src_index];
}

/* One call; with timers (spent), its seconds are added to spent_call[index]. */
static int xfer(const Plan *p, long index, double *spent_call)
{
    const Xfer *x = &p->xfers[index];
    if (!spent_call) return ((Transfer)x->fn)(x->component, x->vr, x->n, x->values);
    double c0 = now();
    int status = ((Transfer)x->fn)(x->component, x->vr, x->n, x->values);
    spent_call[index] += now() - c0;
    return status;
}

/* Points first .. last - 1.  Rows go to rows[i * n_columns ...], times to times[i].  Returns
 * the number of complete rows so far (first + ...); *fail says why it stopped early.  spent
 * (or NULL): seconds added per FMU's doStep, then exchange, record (as Result.timing), then
 * per call of xfers. */
__attribute__((visibility("default")))
long stepping_loop_run(const Plan *p, long first, long last, double *times, double *rows,
                       double *spent, Failure *fail)
{
    fail->what = 0;
    double *spent_call = spent ? spent + p->n_steps_fmu + 2 : NULL;
    for (long i = first; i < last; i++) {
        double t = p->t0 + (double)i * p->h;
        const double *source_row = p->source ? p->source + i * p->source_width : NULL;
        double c0 = spent ? now() : 0.0;
        for (long k = 0; k < p->n_ops; k++) {
            int op = p->ops[2 * k], index = p->ops[2 * k + 1];
            if (op == OP_FILL) {
                fill(&p->fills[index], source_row);
            } else {
                int status = xfer(p, index, spent_call);
                if (status > 1) {
                    fail->what = 1, fail->index = index, fail->status = status;
                    return i;
                }
            }
        }
        double c1 = spent ? now() : 0.0;
        for (long k = 0; k < p->n_late; k++) {
            int status = xfer(p, p->late[k], spent_call);
            if (status > 1) {
                fail->what = 1, fail->index = p->late[k], fail->status = status;
                return i;
            }
        }
        double *row = rows + i * p->n_columns;
        for (long j = 0; j < p->n_columns; j++) {
            const Column *c = &p->columns[j];
            row[j] = value_of(c->src, c->src_kind, c->src_index, source_row);
        }
        times[i] = t;                                  /* the row is complete */
        if (spent) {
            double c2 = now();
            spent[p->n_steps_fmu] += c1 - c0;
            spent[p->n_steps_fmu + 1] += c2 - c1;
        }
        if (i == p->n_points - 1) return i + 1;
        for (long k = 0; k < p->n_steps_fmu; k++) {
            double s0 = spent ? now() : 0.0;
            int status = ((DoStep)p->steps[k].fn)(p->steps[k].component, t, p->h, 1);
            if (spent) spent[k] += now() - s0;
            if (status > 1) {
                fail->what = 2, fail->index = k, fail->status = status;
                return i + 1;
            }
        }
    }
    return last;
}

/* The sizes of the structures, for the Python side to check its layout against. */
__attribute__((visibility("default")))
void stepping_loop_sizes(long out[6])
{
    out[0] = (long)sizeof(Plan), out[1] = (long)sizeof(Fill), out[2] = (long)sizeof(Xfer);
    out[3] = (long)sizeof(Column), out[4] = (long)sizeof(Step), out[5] = (long)sizeof(Failure);
}
