"""FMI 2.0 and FMI 3.0 co-simulation FMUs in one system: an FMI 3.0 FMU's model description in FMI 2.0's terms.

The SSP side (the reader, the edits, the plots) and the master (auv_cosim.master.fmi3_slave) read an FMU's
variables by FMI 2.0's type names, which SSP 1.0's connector types are too (Real, Integer, Boolean, String).
An FMI 3.0 FMU's Float64 is SSP's Real and its Int32 SSP's Integer (the SSP 1.0 connector types map to FMI
2.0's; an FMI 3.0 Float64 holds what an FMI 2.0 Real holds, IEEE 754 binary64, and Int32 what an Integer does):
fmpy's ModelDescription of an FMI 3.0 FMU gets those two names; every other FMI 3.0 type (Float32, Int8, ...,
Binary, Clock) keeps its own, which no connector matches, so a connection to it is refused by name. The
binary of an FMI 3.0 FMU is in binaries/<platform tuple>/ (x86_64-linux), an FMI 2.0 FMU's in
binaries/<platform>/ (linux64).
"""
FMI3_AS_FMI2 = {"Float64": "Real", "Int32": "Integer"}  # FMI 3.0 type -> the FMI 2.0 (and SSP 1.0) type


def is_fmi3(model_description):
    return model_description.fmiVersion.startswith("3.")


def supported(model_description):
    """FMI 2.0 or 3.0."""
    return model_description.fmiVersion == "2.0" or is_fmi3(model_description)


def in_fmi2_terms(model_description):
    """fmpy's ModelDescription with its FMI 3.0 Float64 and Int32 variables named Real and Integer (in place);
    an FMI 2.0 one unchanged. Returns it."""
    if is_fmi3(model_description):
        for variable in model_description.modelVariables:
            variable.type = FMI3_AS_FMI2.get(variable.type, variable.type)
    return model_description


def binary_platform(model_description):
    """The folder of binaries/ with this machine's binary: FMI 3.0's platform tuple, else FMI 2.0's platform."""
    import fmpy

    return fmpy.platform_tuple if is_fmi3(model_description) else fmpy.platform
