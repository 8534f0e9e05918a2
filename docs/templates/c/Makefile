# Build the controller FMU (FMI 2.0 co-simulation, linux64) from model.c and modelDescription.xml with plain make
# and cc: no Python. The FMI 2.0 layer is auv-cosim's own (auv_cosim/fmi/c/ of your clone: the calling sequence,
# the checks of every value, the FMU state); point LAYER at it when you copy this folder elsewhere:
#     make LAYER=/path/to/auv-cosim/auv_cosim/fmi/c
# fmi2_calling_sequence.h here is generated from auv_cosim/fmi/calling_sequence.py (tests/test_c_template.py
# checks it is current). Without the zip tool: make ZIP='python3 -m zipfile -c'. Output: $(MODEL_IDENTIFIER).fmu (default Controller.fmu); `make clean` removes it.
LAYER ?= ../../../auv_cosim/fmi/c
CC ?= cc
ZIP ?= zip -q -r -X
CFLAGS ?= -std=c99 -O2 -ffp-contract=off -Wall -Wextra
MODEL_IDENTIFIER := $(shell sed -n 's/.*modelIdentifier="\([^"]*\)".*/\1/p' modelDescription.xml | head -n 1)
GUID := $(shell sed -n 's/.*guid="\([^"]*\)".*/\1/p' modelDescription.xml | head -n 1)
LAYER_SOURCES := $(LAYER)/fmi2_layer.c $(LAYER)/values.c $(LAYER)/fmu_state.c
BUILD := build
FMU := $(MODEL_IDENTIFIER).fmu

$(FMU): model.c modelDescription.xml fmi2_calling_sequence.h $(LAYER_SOURCES)
	@test -n "$(MODEL_IDENTIFIER)" -a -n "$(GUID)" || { echo "modelDescription.xml: no modelIdentifier or guid" >&2; exit 2; }
	@test -f $(LAYER)/layer.h || { echo "no FMI layer in LAYER=$(LAYER) (make LAYER=<clone>/auv_cosim/fmi/c)" >&2; exit 2; }
	rm -rf $(BUILD) && mkdir -p $(BUILD)/fmu/binaries/linux64 $(BUILD)/fmu/documentation/licenses
	$(CC) $(CFLAGS) -fPIC -shared -fvisibility=hidden -I. -I$(LAYER) \
	    -DMODEL_IDENTIFIER='"$(MODEL_IDENTIFIER)"' -DFMU_GUID='"$(GUID)"' \
	    -o $(BUILD)/fmu/binaries/linux64/$(MODEL_IDENTIFIER).so model.c $(LAYER_SOURCES) -Wl,--no-undefined -lm
	cp modelDescription.xml $(BUILD)/fmu/
	cp $(LAYER)/LICENSE.txt $(BUILD)/fmu/documentation/licenses/fmi2-headers-BSD-2-Clause.txt
	rm -f $@ && cd $(BUILD)/fmu && $(ZIP) ../../$@ modelDescription.xml binaries documentation

clean:
	rm -rf $(BUILD) $(FMU)

.PHONY: clean
