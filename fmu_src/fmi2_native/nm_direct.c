/* The model's functions as plain exported symbols, for ctypes (the tests that run the C
 * model beside the Python one, compiled_model.py) without the FMI layer. */
#include "native_model.h"

NM_EXPORT size_t nm_state_size(void) { return NM_MODEL.state_size; }
NM_EXPORT int nm_n_variables(void) { return NM_MODEL.n_variables; }
NM_EXPORT const NmVariable *nm_variables(void) { return NM_MODEL.variables; }
NM_EXPORT int nm_instantiate(void *state, NmContext *ctx) { return NM_MODEL.instantiate(state, ctx); }
NM_EXPORT int nm_advance(void *state, NmContext *ctx, double h, double t_end)
{
    return NM_MODEL.advance(state, ctx, h, t_end);
}
NM_EXPORT int nm_feedthrough(void *state, NmContext *ctx) { return NM_MODEL.feedthrough(state, ctx); }
NM_EXPORT int nm_retune(void *state, NmContext *ctx, int vr, double value)
{
    return NM_MODEL.retune(state, ctx, vr, value);
}
NM_EXPORT int nm_watches(const void *state, int vr) { return NM_MODEL.watches(state, vr); }
NM_EXPORT int nm_uses_host_time(void) { return NM_MODEL.uses_host_time; }
