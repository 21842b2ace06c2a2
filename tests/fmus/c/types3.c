/* A small FMI 3.0 co-simulation FMU in C: one input and one output of every FMI 3 scalar type, a
 * Binary, an Enumeration and an array, for the host's type handling (pythonfmu3 has none of these).
 *
 * Built by tests/fmus/testfmus.py with the FMI 3 headers that FMPy ships (fmpy/c-code) as Feedthrough3;
 * its modelDescription.xml is written by the builder (value references as below).
 *
 *   0            time          Float64 independent
 *   2k+1, 2k+2   <T>_in, <T>_out   for T = Float64, Float32, Int8, UInt8, Int16, UInt16, Int32, UInt32,
 *                                  Int64, UInt64, Boolean, Enumeration (Int64 on the C API), Binary
 *                                  (k = 0 .. 12): the output is the input at the end of each step
 *   30           steps         UInt64 output   steps completed
 *   31           vec           Float64[3] output   (time, 2 time, 3 time)
 *   32           Binary_stamp  Binary output   Binary_in's bytes, then one byte: steps completed mod 256
 *                              (what a host passes on changes every step)
 *   34           Binary_sum    Int32 output    the sum of Binary_in's bytes (a Binary's effect in a number)
 *
 * fmi3Get<T> of a value reference of another type is an error (logged), as the standard has it.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

enum { T_F64, T_F32, T_I8, T_U8, T_I16, T_U16, T_I32, T_U32, T_I64, T_U64, T_BOOL, T_ENUM, T_BIN, N_TYPES };
enum { VR_TIME = 0, VR_STEPS = 30, VR_VEC = 31, VR_STAMP = 32, VR_SUM = 34, N_VR = 35 };   /* odd value references are the inputs */
#define MAX_BINARY 64

typedef struct {
    double f;          /* Float64, Float32 */
    int64_t i;         /* signed integers, Enumeration, Boolean */
    uint64_t u;        /* unsigned integers */
    uint8_t bin[MAX_BINARY + 1];   /* Binary_stamp: an input's bytes and one more */
    size_t bin_size;
} Value;

typedef struct {
    char *name;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    double time;
    int initializing;  /* in Initialization Mode: the outputs follow the inputs at once */
    Value v[N_VR];
} Instance;

static int type_of(fmi3ValueReference vr) {
    return (vr >= 1 && vr <= 2 * N_TYPES) ? (int)((vr - 1) / 2) : vr == VR_TIME ? T_F64 : vr == VR_STEPS ? T_U64
           : vr == VR_STAMP ? T_BIN : vr == VR_SUM ? T_I32 : -1;
}

static fmi3Status say(Instance *m, fmi3Status status, const char *text) {
    if (m && m->log) m->log(m->env, status, status == fmi3OK ? "logAll" : "logStatusError", text);
    return status;
}

static fmi3Status stub(fmi3Instance instance, const char *call) {
    char text[128];
    snprintf(text, sizeof text, "%s is not supported by this FMU", call);
    return say(instance, fmi3Error, text);
}

static fmi3Status wrong(Instance *m, const char *call, fmi3ValueReference vr) {
    char text[160];
    snprintf(text, sizeof text, "%s: value reference %u is not a variable of that type", call, (unsigned)vr);
    return say(m, fmi3Error, text);
}

static void start_values(Instance *m) {
    memset(m->v, 0, sizeof m->v);
    m->time = 0.0;
    m->v[2 * T_ENUM + 1].i = m->v[2 * T_ENUM + 2].i = 1;
    m->v[2 * T_BIN + 1].bin[0] = 0x01; m->v[2 * T_BIN + 1].bin[1] = 0x02;
    m->v[2 * T_BIN + 1].bin_size = m->v[2 * T_BIN + 2].bin_size = 2;
    m->v[2 * T_BIN + 2].bin[0] = 0x01; m->v[2 * T_BIN + 2].bin[1] = 0x02;
}

static void outputs(Instance *m) {
    for (int k = 0; k < N_TYPES; k++) m->v[2 * k + 2] = m->v[2 * k + 1];
    Value *in = &m->v[2 * T_BIN + 1], *stamp = &m->v[VR_STAMP];
    memcpy(stamp->bin, in->bin, in->bin_size);
    stamp->bin[in->bin_size] = (uint8_t)(m->v[VR_STEPS].u & 0xff);
    stamp->bin_size = in->bin_size + 1;
    m->v[VR_SUM].i = 0;
    for (size_t k = 0; k < in->bin_size; k++) m->v[VR_SUM].i += in->bin[k];
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    (void)instance; (void)loggingOn; (void)nCategories; (void)categories;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn; (void)eventModeUsed;
    (void)earlyReturnAllowed; (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    Instance *m = calloc(1, sizeof *m);
    if (!m) return NULL;
    m->name = strdup(instanceName ? instanceName : "");
    m->env = instanceEnvironment;
    m->log = logMessage;
    start_values(m);
    return m;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance *m = instance;
    if (!m) return;
    free(m->name);
    free(m);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    ((Instance *)instance)->time = startTime;
    ((Instance *)instance)->initializing = 1;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    ((Instance *)instance)->initializing = 0;
    outputs(instance);
    return fmi3OK;
}
fmi3Status fmi3Terminate(fmi3Instance instance) { (void)instance; return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance instance) { start_values(instance); return fmi3OK; }

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    Instance *m = instance;
    m->time = currentCommunicationPoint + communicationStepSize;
    m->v[VR_STEPS].u++;
    outputs(m);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = m->time;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference; (void)nDependencies;
    return stub(instance, "fmi3GetNumberOfVariableDependencies");
}

/* Get and set of the numeric types: one body, the C type and the field it lives in. */
#define NUMERIC(T, CODE, CTYPE, FIELD)                                                                          \
fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, CTYPE values[],       \
                      size_t nValues) {                                                                         \
    Instance *m = instance;                                                                                     \
    (void)nValues;                                                                                              \
    if (m->initializing) outputs(m);                                                                            \
    for (size_t i = 0; i < nvr; i++) {                                                                          \
        if (CODE == T_F64 && vr[i] == VR_TIME) { values[i] = (CTYPE)m->time; continue; }                       \
        if (CODE == T_F64 && vr[i] == VR_VEC) return wrong(m, "fmi3GetFloat64 (an array: use nValues 3)", vr[i]); \
        if (type_of(vr[i]) != CODE) return wrong(m, "fmi3Get" #T, vr[i]);                                       \
        values[i] = (CTYPE)m->v[vr[i]].FIELD;                                                                   \
    }                                                                                                           \
    return fmi3OK;                                                                                              \
}                                                                                                               \
fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const CTYPE values[],  \
                      size_t nValues) {                                                                         \
    Instance *m = instance;                                                                                     \
    (void)nValues;                                                                                              \
    for (size_t i = 0; i < nvr; i++) {                                                                          \
        if (type_of(vr[i]) != CODE || vr[i] % 2 != 1) return wrong(m, "fmi3Set" #T " (an input)", vr[i]);      \
        m->v[vr[i]].FIELD = values[i];                                                                          \
    }                                                                                                           \
    return fmi3OK;                                                                                              \
}

NUMERIC(Float32, T_F32, fmi3Float32, f)
NUMERIC(Int8, T_I8, fmi3Int8, i)
NUMERIC(UInt8, T_U8, fmi3UInt8, u)
NUMERIC(Int16, T_I16, fmi3Int16, i)
NUMERIC(UInt16, T_U16, fmi3UInt16, u)
NUMERIC(Int32, T_I32, fmi3Int32, i)
NUMERIC(UInt32, T_U32, fmi3UInt32, u)
NUMERIC(Boolean, T_BOOL, fmi3Boolean, i)

/* Float64 has the array too; Int64 also carries the Enumeration; UInt64 the step count. */
fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    Instance *m = instance;
    if (m->initializing) outputs(m);
    size_t at = 0;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == VR_VEC) {
            if (at + 3 > nValues) return wrong(m, "fmi3GetFloat64 (the array vec needs 3 values)", vr[i]);
            for (int j = 1; j <= 3; j++) values[at++] = j * m->time;
            continue;
        }
        if (at + 1 > nValues) return wrong(m, "fmi3GetFloat64 (too few values)", vr[i]);
        if (vr[i] == VR_TIME) { values[at++] = m->time; continue; }
        if (type_of(vr[i]) != T_F64) return wrong(m, "fmi3GetFloat64", vr[i]);
        values[at++] = m->v[vr[i]].f;
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    Instance *m = instance;
    (void)nValues;
    for (size_t i = 0; i < nvr; i++) {
        if (type_of(vr[i]) != T_F64 || vr[i] % 2 != 1) return wrong(m, "fmi3SetFloat64 (an input)", vr[i]);
        m->v[vr[i]].f = values[i];
    }
    return fmi3OK;
}

static int is_int64(fmi3ValueReference vr) { return type_of(vr) == T_I64 || type_of(vr) == T_ENUM; }

fmi3Status fmi3GetInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int64 values[],
                        size_t nValues) {
    Instance *m = instance;
    if (m->initializing) outputs(m);
    (void)nValues;
    for (size_t i = 0; i < nvr; i++) {
        if (!is_int64(vr[i])) return wrong(m, "fmi3GetInt64", vr[i]);
        values[i] = m->v[vr[i]].i;
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int64 values[],
                        size_t nValues) {
    Instance *m = instance;
    (void)nValues;
    for (size_t i = 0; i < nvr; i++) {
        if (!is_int64(vr[i]) || vr[i] % 2 != 1) return wrong(m, "fmi3SetInt64 (an input)", vr[i]);
        m->v[vr[i]].i = values[i];
    }
    return fmi3OK;
}

fmi3Status fmi3GetUInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 values[],
                         size_t nValues) {
    Instance *m = instance;
    if (m->initializing) outputs(m);
    (void)nValues;
    for (size_t i = 0; i < nvr; i++) {
        if (type_of(vr[i]) != T_U64) return wrong(m, "fmi3GetUInt64", vr[i]);
        values[i] = m->v[vr[i]].u;
    }
    return fmi3OK;
}

fmi3Status fmi3SetUInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3UInt64 values[], size_t nValues) {
    Instance *m = instance;
    (void)nValues;
    for (size_t i = 0; i < nvr; i++) {
        if (type_of(vr[i]) != T_U64 || vr[i] % 2 != 1) return wrong(m, "fmi3SetUInt64 (an input)", vr[i]);
        m->v[vr[i]].u = values[i];
    }
    return fmi3OK;
}

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    Instance *m = instance;
    if (m->initializing) outputs(m);
    (void)nValues;
    for (size_t i = 0; i < nvr; i++) {
        if (type_of(vr[i]) != T_BIN) return wrong(m, "fmi3GetBinary", vr[i]);
        valueSizes[i] = m->v[vr[i]].bin_size;
        values[i] = m->v[vr[i]].bin;
    }
    return fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    Instance *m = instance;
    (void)nValues;
    for (size_t i = 0; i < nvr; i++) {
        if (type_of(vr[i]) != T_BIN || vr[i] % 2 != 1 || valueSizes[i] > MAX_BINARY)
            return wrong(m, "fmi3SetBinary (an input of at most 64 bytes)", vr[i]);
        memcpy(m->v[vr[i]].bin, values[i], valueSizes[i]);
        m->v[vr[i]].bin_size = valueSizes[i];
    }
    return fmi3OK;
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3String values[],
                         size_t nValues) {
    (void)vr; (void)nvr; (void)values; (void)nValues;
    return stub(instance, "fmi3GetString (this FMU has no String)");
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3String values[],
                         size_t nValues) {
    (void)vr; (void)nvr; (void)values; (void)nValues;
    return stub(instance, "fmi3SetString (this FMU has no String)");
}

/* --- the rest of the FMI 3 API: not supported (every call logs why and returns fmi3Error) --- */
fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage) { return NULL; }
fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate, fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) { return NULL; }
fmi3Status fmi3EnterEventMode(fmi3Instance instance) { return stub(instance, "fmi3EnterEventMode"); }
fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Clock values[]) { return stub(instance, "fmi3GetClock"); }
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Clock values[]) { return stub(instance, "fmi3SetClock"); }
fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent, size_t elementIndicesOfDependent[], fmi3ValueReference independents[], size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[], size_t nDependencies) { return stub(instance, "fmi3GetVariableDependencies"); }
fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState* FMUState) { return stub(instance, "fmi3GetFMUState"); }
fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) { return stub(instance, "fmi3SetFMUState"); }
fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState* FMUState) { return stub(instance, "fmi3FreeFMUState"); }
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t* size) { return stub(instance, "fmi3SerializedFMUStateSize"); }
fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size) { return stub(instance, "fmi3SerializeFMUState"); }
fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size, fmi3FMUState* FMUState) { return stub(instance, "fmi3DeserializeFMUState"); }
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) { return stub(instance, "fmi3GetDirectionalDerivative"); }
fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) { return stub(instance, "fmi3GetAdjointDerivative"); }
fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) { return stub(instance, "fmi3EnterConfigurationMode"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) { return stub(instance, "fmi3ExitConfigurationMode"); }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) { return stub(instance, "fmi3GetIntervalDecimal"); }
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) { return stub(instance, "fmi3GetIntervalFraction"); }
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 shifts[]) { return stub(instance, "fmi3GetShiftDecimal"); }
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) { return stub(instance, "fmi3GetShiftFraction"); }
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 intervals[]) { return stub(instance, "fmi3SetIntervalDecimal"); }
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) { return stub(instance, "fmi3SetIntervalFraction"); }
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 shifts[]) { return stub(instance, "fmi3SetShiftDecimal"); }
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) { return stub(instance, "fmi3SetShiftFraction"); }
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) { return stub(instance, "fmi3EvaluateDiscreteStates"); }
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean* discreteStatesNeedUpdate, fmi3Boolean* terminateSimulation, fmi3Boolean* nominalsOfContinuousStatesChanged, fmi3Boolean* valuesOfContinuousStatesChanged, fmi3Boolean* nextEventTimeDefined, fmi3Float64* nextEventTime) { return stub(instance, "fmi3UpdateDiscreteStates"); }
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { return stub(instance, "fmi3EnterContinuousTimeMode"); }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean* enterEventMode, fmi3Boolean* terminateSimulation) { return stub(instance, "fmi3CompletedIntegratorStep"); }
fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) { return stub(instance, "fmi3SetTime"); }
fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates) { return stub(instance, "fmi3SetContinuousStates"); }
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates) { return stub(instance, "fmi3GetContinuousStateDerivatives"); }
fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) { return stub(instance, "fmi3GetEventIndicators"); }
fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) { return stub(instance, "fmi3GetContinuousStates"); }
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates) { return stub(instance, "fmi3GetNominalsOfContinuousStates"); }
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t* nEventIndicators) { return stub(instance, "fmi3GetNumberOfEventIndicators"); }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t* nContinuousStates) { return stub(instance, "fmi3GetNumberOfContinuousStates"); }
fmi3Status fmi3EnterStepMode(fmi3Instance instance) { return stub(instance, "fmi3EnterStepMode"); }
fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) { return stub(instance, "fmi3GetOutputDerivatives"); }
fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime) { return stub(instance, "fmi3ActivateModelPartition"); }
