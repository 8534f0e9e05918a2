"""The C sources of the native FMUs (auv_cosim.build.native compiles them): the shared FMI 2.0 layer in fmi/, one
file per model in models/."""
