"""The FMI 2.0 co-simulation calling sequence: in which states of an FMU instance each function may be called.

One table, the data the FMUs' status shim (auv_cosim/fmi/c/fmi2_status_shim.c) is compiled with, and the
tests check every FMU against. Source: FMI 2.0.4 specification, section 4.2.4 "State Machine of Calling
Sequence from Master to Slave", the table of the functions against the states (unchanged since FMI 2.0);
the same sets as the masks MASK_fmi2<Function> of modelica/Reference-FMUs' fmi2Functions.c (versions with
the error state) and of the FMU SDK. An entry of the standard's table with a condition counts as allowed:
conditions 1, 3 and 6 (which variables a setter may set in which state) are the FMU's own checks
(auv_cosim.fmi.slave: outputs are never set, fixed parameters not after initialisation); 7 and 8 (getters in
error states: values for debugging only) are allowed calls.

The transitions (the standard's state diagram): fmi2Instantiate and fmi2Reset lead to instantiated,
fmi2EnterInitializationMode to initializationMode, fmi2ExitInitializationMode and fmi2DoStep (fmi2OK) to
stepComplete, fmi2DoStep returning fmi2Discard to stepFailed (fmi2Pending: stepInProgress), fmi2Terminate
to terminated, fmi2SetFMUstate to the state the FMU state was taken in, and any function returning
fmi2Error to error, fmi2Fatal to fatal. fmi2GetTypesPlatform and fmi2GetVersion take no instance; a call
outside its states returns fmi2Error and logs "<function> is not allowed in state <state>".
"""
STATES = ("instantiated", "initializationMode", "stepComplete", "stepInProgress", "stepFailed", "stepCanceled",
          "terminated", "error", "fatal")
# the states the project's FMUs can be in: their doStep finishes within the call (never fmi2Pending, so no
# stepInProgress or stepCanceled), refuses with fmi2Error rather than fmi2Discard (no stepFailed), and no
# function raises into pythonfmu (no fatal)
REACHABLE_STATES = ("instantiated", "initializationMode", "stepComplete", "terminated", "error")

_ALIVE = ("instantiated", "initializationMode", "stepComplete", "stepInProgress", "stepFailed", "stepCanceled",
          "terminated", "error")  # every state but fatal
_INSTANCE = ("instantiated", "initializationMode", "stepComplete", "stepFailed", "stepCanceled", "terminated",
             "error")  # ... and not while an asynchronous step runs
_VALUES = ("initializationMode", "stepComplete", "stepFailed", "stepCanceled", "terminated", "error")
_SETTABLE = ("instantiated", "initializationMode", "stepComplete")
_STATUS = ("stepComplete", "stepInProgress", "stepFailed", "terminated")

ALLOWED = {  # function: the states in which it may be called
    "fmi2GetTypesPlatform": _ALIVE,
    "fmi2GetVersion": _ALIVE,
    "fmi2SetDebugLogging": _ALIVE,
    "fmi2FreeInstance": _INSTANCE,
    "fmi2SetupExperiment": ("instantiated",),
    "fmi2EnterInitializationMode": ("instantiated",),
    "fmi2ExitInitializationMode": ("initializationMode",),
    "fmi2Terminate": ("stepComplete", "stepFailed"),
    "fmi2Reset": _INSTANCE,
    "fmi2GetReal": _VALUES,
    "fmi2GetInteger": _VALUES,
    "fmi2GetBoolean": _VALUES,
    "fmi2GetString": _VALUES,
    "fmi2SetReal": _SETTABLE,
    "fmi2SetInteger": _SETTABLE,
    "fmi2SetBoolean": _SETTABLE,
    "fmi2SetString": _SETTABLE,
    "fmi2GetFMUstate": _INSTANCE,
    "fmi2SetFMUstate": _INSTANCE,
    "fmi2FreeFMUstate": _INSTANCE,
    "fmi2SerializedFMUstateSize": _INSTANCE,
    "fmi2SerializeFMUstate": _INSTANCE,
    "fmi2DeSerializeFMUstate": _INSTANCE,
    "fmi2GetDirectionalDerivative": _VALUES,
    "fmi2SetRealInputDerivatives": _SETTABLE,
    "fmi2GetRealOutputDerivatives": ("stepComplete", "stepFailed", "stepCanceled", "terminated", "error"),
    "fmi2DoStep": ("stepComplete",),
    "fmi2CancelStep": ("stepInProgress",),
    "fmi2GetStatus": _STATUS,
    "fmi2GetRealStatus": _STATUS,
    "fmi2GetIntegerStatus": _STATUS,
    "fmi2GetBooleanStatus": _STATUS,
    "fmi2GetStringStatus": _STATUS,
}

# fmi2SetFMUstate leads to the state the FMU state was taken in: the slave logs that state's name with this
# category (status fmi2OK) once it has set an FMU state, and the shim takes it from there
STATE_REPORT_CATEGORY = "auvCosimFmuStateMode"


def c_header():
    """The table as C: a bit per state (STATE_<state>), STATE_NAMES, and ALLOWED_<function> masks."""
    lines = ["/* Generated from auv_cosim/fmi/calling_sequence.py (FMI 2.0.4, section 4.2.4): do not edit. */"]
    lines += [f"#define STATE_{state} (1u << {bit})" for bit, state in enumerate(STATES)]
    lines.append(f"#define STATE_COUNT {len(STATES)}")
    lines.append("static const char *const STATE_NAMES[STATE_COUNT] = {"
                 + ", ".join(f'"{state}"' for state in STATES) + "};")
    for function, states in ALLOWED.items():
        lines.append(f"#define ALLOWED_{function} (" + " | ".join(f"STATE_{s}" for s in states) + ")")
    lines.append(f'#define STATE_REPORT_CATEGORY "{STATE_REPORT_CATEGORY}"')
    return "\n".join(lines) + "\n"
