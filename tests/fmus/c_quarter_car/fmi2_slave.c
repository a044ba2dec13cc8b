/* FMI 2.0 co-simulation wrapper of quarter_car.c ("road height in, tyre force out").
 *
 * Interface (value references come from the generated variables.h, see build.py):
 *   parameters mb, mw, ks, cs, kt, ct, g   input zr [m]   outputs Fz [kN], zb, vb, ab, zw [m, m/s, m/s2]
 * The force output is in kN on purpose, so that a scenario must declare scale = 1000.
 * Inputs set before fmi2DoStep(t, h) are the values at t + h (docs/interface.md step semantics).
 * The FMU state is a plain copy of Snapshot; serialisation is its bytes behind a tag. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "quarter_car.h"
#include "variables.h"

#define STATE_TAG "CQC1"
#define STATE_TAG_LEN 4
#define KILONEWTON 1000.0

typedef enum { MODE_INSTANTIATED, MODE_INIT, MODE_STEP, MODE_TERMINATED, MODE_ERROR } Mode;

/* Everything an FMU state restores: parameters, dynamic state, input, time, mode. */
typedef struct {
    QcParams params;
    QcState state;
    double road;
    double time;
    Mode mode;
} Snapshot;

typedef struct {
    Snapshot s;
    char *name;
    fmi2CallbackFunctions cb;
    fmi2Boolean logging;
} Instance;

static void log_msg(Instance *inst, fmi2Status status, const char *category, const char *fmt, ...)
{
    char message[512];
    va_list args;
    if (inst->cb.logger == NULL) return;
    if (status == fmi2OK && !inst->logging) return;
    va_start(args, fmt);
    vsnprintf(message, sizeof message, fmt, args);
    va_end(args);
    inst->cb.logger(inst->cb.componentEnvironment, inst->name, status, category, "%s", message);
}

static void *alloc_mem(Instance *inst, size_t size)
{
    if (inst->cb.allocateMemory) return inst->cb.allocateMemory(1, size);
    return calloc(1, size);
}

static void free_mem(Instance *inst, void *p)
{
    if (p == NULL) return;
    if (inst->cb.freeMemory) inst->cb.freeMemory(p); else free(p);
}

static fmi2Status fail(Instance *inst, const char *fmt, const char *what)
{
    log_msg(inst, fmi2Error, "logStatusError", fmt, what);
    return fmi2Error;
}

/* Outputs are those of static equilibrium on the current road until the first step. */
static const QcState *current_state(Instance *inst, QcState *scratch)
{
    if (inst->s.mode == MODE_INSTANTIATED || inst->s.mode == MODE_INIT) {
        qc_rest(&inst->s.params, inst->s.road, scratch);
        return scratch;
    }
    return &inst->s.state;
}

static double *parameter_slot(Instance *inst, fmi2ValueReference vr)
{
    QcParams *p = &inst->s.params;
    switch (vr) {
    case VR_MB: return &p->body_mass;
    case VR_MW: return &p->wheel_mass;
    case VR_KS: return &p->susp_stiffness;
    case VR_CS: return &p->susp_damping;
    case VR_KT: return &p->tyre_stiffness;
    case VR_CT: return &p->tyre_damping;
    case VR_G: return &p->gravity;
    default: return NULL;
    }
}

/* Start values of the model description, time 0, not yet initialised. */
static void set_defaults(Instance *inst)
{
    memset(&inst->s, 0, sizeof inst->s);
    inst->s.params.body_mass = START_MB;
    inst->s.params.wheel_mass = START_MW;
    inst->s.params.susp_stiffness = START_KS;
    inst->s.params.susp_damping = START_CS;
    inst->s.params.tyre_stiffness = START_KT;
    inst->s.params.tyre_damping = START_CT;
    inst->s.params.gravity = START_G;
    inst->s.road = START_ZR;
    inst->s.mode = MODE_INSTANTIATED;
}

/* ---- inquiry, instantiation, logging ------------------------------------------------- */

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                           const fmi2String categories[])
{
    (void)nCategories; (void)categories;
    ((Instance *)c)->logging = loggingOn;
    return fmi2OK;
}

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                          fmi2String fmuResourceLocation,
                                          const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                                          fmi2Boolean loggingOn)
{
    Instance probe, *inst;
    (void)fmuResourceLocation; (void)visible;
    if (functions == NULL || instanceName == NULL) return NULL;
    memset(&probe, 0, sizeof probe);
    probe.cb = *functions;
    probe.name = (char *)instanceName;
    if (fmuType != fmi2CoSimulation) {
        log_msg(&probe, fmi2Error, "logStatusError", "only co-simulation is supported");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID) != 0) {
        log_msg(&probe, fmi2Error, "logStatusError", "GUID %s does not match this binary",
                fmuGUID ? fmuGUID : "(null)");
        return NULL;
    }
    inst = alloc_mem(&probe, sizeof *inst);
    if (inst == NULL) return NULL;
    memset(inst, 0, sizeof *inst);
    inst->cb = *functions;
    inst->logging = loggingOn;
    inst->name = alloc_mem(inst, strlen(instanceName) + 1);
    if (inst->name == NULL) { free_mem(inst, inst); return NULL; }
    strcpy(inst->name, instanceName);
    set_defaults(inst);
    return inst;
}

FMI2_Export void fmi2FreeInstance(fmi2Component c)
{
    Instance *inst = c;
    if (inst == NULL) return;
    free_mem(inst, inst->name);
    free_mem(inst, inst);
}

/* ---- initialisation and termination -------------------------------------------------- */

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                           fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *inst = c;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (inst->s.mode != MODE_INSTANTIATED) return fail(inst, "%s", "fmi2SetupExperiment only after fmi2Instantiate");
    inst->s.time = startTime;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    Instance *inst = c;
    if (inst->s.mode != MODE_INSTANTIATED) return fail(inst, "%s", "fmi2EnterInitializationMode called twice");
    inst->s.mode = MODE_INIT;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Instance *inst = c;
    const char *problem = qc_check(&inst->s.params);
    if (inst->s.mode != MODE_INIT) return fail(inst, "%s", "fmi2ExitInitializationMode outside initialisation mode");
    if (problem != NULL) {
        inst->s.mode = MODE_ERROR;
        return fail(inst, "invalid parameters: %s", problem);
    }
    qc_rest(&inst->s.params, inst->s.road, &inst->s.state);
    inst->s.mode = MODE_STEP;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component c)
{
    ((Instance *)c)->s.mode = MODE_TERMINATED;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Reset(fmi2Component c)
{
    set_defaults(c);
    return fmi2OK;
}

/* ---- variable access ------------------------------------------------------------------ */

FMI2_Export fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    Instance *inst = c;
    QcState scratch;
    const QcState *s;
    size_t i;
    if (inst->s.mode == MODE_ERROR) return fail(inst, "%s", "fmi2GetReal after an error");
    s = current_state(inst, &scratch);
    for (i = 0; i < nvr; i++) {
        double *slot = parameter_slot(inst, vr[i]);
        if (slot != NULL) { value[i] = *slot; continue; }
        switch (vr[i]) {
        case VR_ZR: value[i] = inst->s.road; break;
        case VR_FZ: value[i] = s->force / KILONEWTON; break;
        case VR_ZB: value[i] = s->zb; break;
        case VR_VB: value[i] = s->vb; break;
        case VR_AB: value[i] = s->ab; break;
        case VR_ZW: value[i] = s->zw; break;
        default:
            log_msg(inst, fmi2Error, "logStatusError", "fmi2GetReal: unknown value reference %u", vr[i]);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    Instance *inst = c;
    size_t i;
    if (inst->s.mode == MODE_ERROR || inst->s.mode == MODE_TERMINATED)
        return fail(inst, "%s", "fmi2SetReal after an error or termination");
    for (i = 0; i < nvr; i++) {
        double *slot = parameter_slot(inst, vr[i]);
        if (slot != NULL) {
            if (inst->s.mode == MODE_STEP) {
                log_msg(inst, fmi2Error, "logStatusError",
                        "fmi2SetReal: parameter %u is fixed after initialisation", vr[i]);
                return fmi2Error;
            }
            *slot = value[i];
        } else if (vr[i] == VR_ZR) {
            inst->s.road = value[i];
        } else {
            log_msg(inst, fmi2Error, "logStatusError", "fmi2SetReal: value reference %u is not settable", vr[i]);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

/* The model has only Real variables. */
static fmi2Status no_variables(Instance *inst, size_t nvr, const char *call)
{
    return nvr == 0 ? fmi2OK : fail(inst, "%s: this FMU has only Real variables", call);
}

FMI2_Export fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{ (void)vr; (void)value; return no_variables(c, nvr, "fmi2GetInteger"); }
FMI2_Export fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{ (void)vr; (void)value; return no_variables(c, nvr, "fmi2GetBoolean"); }
FMI2_Export fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{ (void)vr; (void)value; return no_variables(c, nvr, "fmi2GetString"); }
FMI2_Export fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{ (void)vr; (void)value; return no_variables(c, nvr, "fmi2SetInteger"); }
FMI2_Export fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{ (void)vr; (void)value; return no_variables(c, nvr, "fmi2SetBoolean"); }
FMI2_Export fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{ (void)vr; (void)value; return no_variables(c, nvr, "fmi2SetString"); }

/* ---- FMU state ------------------------------------------------------------------------ */

FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    Instance *inst = c;
    Snapshot *snap = *FMUstate;
    if (snap == NULL) {
        snap = alloc_mem(inst, sizeof *snap);
        if (snap == NULL) return fail(inst, "%s", "fmi2GetFMUstate: out of memory");
    }
    memcpy(snap, &inst->s, sizeof *snap);
    *FMUstate = snap;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    Instance *inst = c;
    if (FMUstate == NULL) return fail(inst, "%s", "fmi2SetFMUstate: null state");
    memcpy(&inst->s, FMUstate, sizeof inst->s);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    if (FMUstate == NULL) return fmi2OK;
    free_mem(c, *FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)c; (void)FMUstate;
    *size = STATE_TAG_LEN + sizeof(Snapshot);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                             size_t size)
{
    Instance *inst = c;
    if (FMUstate == NULL || size < STATE_TAG_LEN + sizeof(Snapshot))
        return fail(inst, "%s", "fmi2SerializeFMUstate: null state or buffer too small");
    memcpy(serializedState, STATE_TAG, STATE_TAG_LEN);
    memcpy(serializedState + STATE_TAG_LEN, FMUstate, sizeof(Snapshot));
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                               fmi2FMUstate *FMUstate)
{
    Instance *inst = c;
    Snapshot *snap;
    if (size != STATE_TAG_LEN + sizeof(Snapshot) || memcmp(serializedState, STATE_TAG, STATE_TAG_LEN) != 0)
        return fail(inst, "%s", "fmi2DeSerializeFMUstate: not a state of this FMU");
    snap = *FMUstate;
    if (snap == NULL) {
        snap = alloc_mem(inst, sizeof *snap);
        if (snap == NULL) return fail(inst, "%s", "fmi2DeSerializeFMUstate: out of memory");
    }
    memcpy(snap, serializedState + STATE_TAG_LEN, sizeof *snap);
    *FMUstate = snap;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                                    size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                                    size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return fail(c, "%s", "fmi2GetDirectionalDerivative: not provided");
}

/* ---- co-simulation -------------------------------------------------------------------- */

FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return fail(c, "%s", "fmi2SetRealInputDerivatives: not supported");
}

FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return fail(c, "%s", "fmi2GetRealOutputDerivatives: not supported");
}

FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *inst = c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (inst->s.mode != MODE_STEP) return fail(inst, "%s", "fmi2DoStep outside step mode");
    if (!(communicationStepSize > 0.0)) return fail(inst, "%s", "fmi2DoStep: step size must be > 0");
    qc_step(&inst->s.params, &inst->s.state, communicationStepSize, inst->s.road);
    inst->s.time = currentCommunicationPoint + communicationStepSize;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2OK; }

FMI2_Export fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{ (void)c; (void)s; *value = fmi2OK; return fmi2OK; }

FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *inst = c;
    if (s != fmi2LastSuccessfulTime) return fail(inst, "%s", "fmi2GetRealStatus: only fmi2LastSuccessfulTime");
    *value = inst->s.time;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{ (void)s; (void)value; return fail(c, "%s", "fmi2GetIntegerStatus: no integer status"); }

FMI2_Export fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    if (s != fmi2Terminated) return fail(c, "%s", "fmi2GetBooleanStatus: only fmi2Terminated");
    *value = ((Instance *)c)->s.mode == MODE_TERMINATED;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{ (void)s; (void)value; return fail(c, "%s", "fmi2GetStringStatus: no string status"); }
