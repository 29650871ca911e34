# proto/: the DBC, the generated tables and the table-driven codec.
PROTO_GEN_H := $(BUILD)/gen/tsc_proto.h
PROTO_GEN_C := $(BUILD)/gen/tsc_proto.c
GEN_HEADERS += $(PROTO_GEN_H)
# Authenticated frames (tsc_sec) over keyed BLAKE2b: Monocypher by default (robots, and any
# program that runs them), libsodium for the host programs (PROTO_HOST_SRCS + SODIUM_LIBS).
# Monocypher's source is fetched by make deps (tools/deps.d/monocypher.sh) into build/.
MONOCYPHER_DIR := $(BUILD)/third_party/monocypher
MONOCYPHER_C := $(MONOCYPHER_DIR)/monocypher.c
MAC_MONOCYPHER_SRCS := proto/tsc_mac_monocypher.c $(MONOCYPHER_C)
MAC_SODIUM_SRCS := proto/tsc_mac_sodium.c
SODIUM_LIBS := $(shell pkg-config --libs libsodium 2>/dev/null || echo -lsodium)
PROTO_SRCS := proto/tsc_codec.c $(PROTO_GEN_C) proto/tsc_sec.c $(MAC_MONOCYPHER_SRCS)
PROTO_HOST_SRCS := $(filter-out $(MAC_MONOCYPHER_SRCS),$(PROTO_SRCS)) $(MAC_SODIUM_SRCS)
KEYFILE_SRCS := proto/tsc_keyfile.c
CPPFLAGS += -I$(MONOCYPHER_DIR)

$(MONOCYPHER_DIR)/monocypher.c $(MONOCYPHER_DIR)/monocypher.h:
	@echo "error: $@ is missing; run 'make deps' first (it fetches Monocypher 4.0.3)" >&2; exit 1
# Third-party code keeps its own warnings: ours (-Wconversion ... -Werror) are not its rules.
$(BUILD)/obj/$(MONOCYPHER_DIR)/%.o $(BUILD)/san/obj/$(MONOCYPHER_DIR)/%.o: CFLAGS := $(CSTD) $(OPT) -w
$(BUILD)/obj/proto/tsc_mac_monocypher.o $(BUILD)/san/obj/proto/tsc_mac_monocypher.o: $(MONOCYPHER_DIR)/monocypher.h

$(PROTO_GEN_H) $(PROTO_GEN_C) &: proto/tsc.dbc proto/gen_codec.py | $(PY)
	$(PY) proto/gen_codec.py proto/tsc.dbc $(BUILD)/gen

$(PY):
	@echo "error: $(VENV) is missing; run 'make deps' first" >&2; exit 1

$(eval $(call unit_test,test_proto,tests/unit/test_proto.c tests/unit/vectors.c $(PROTO_SRCS)))
$(eval $(call program,$(BUILD)/tests/codec_cli,tests/proto/codec_cli.c $(PROTO_SRCS)))

## proto-doc: rewrite the generated tables in proto/README.md and proto/tsc_fleet.dbc from the DBC
proto-doc:
	$(PY) proto/dbc_doc.py proto/tsc.dbc proto/README.md
	$(PY) proto/gen_fleet_dbc.py proto/tsc.dbc proto/tsc_fleet.dbc
.PHONY: proto-doc

# The MAC and the engine, once over each backend.
$(eval $(call unit_test,test_sec,tests/unit/test_sec.c $(PROTO_SRCS)))
$(eval $(call unit_test,test_sec_sodium,tests/unit/test_sec.c $(PROTO_HOST_SRCS)))
$(BUILD)/tests/test_sec_sodium $(BUILD)/san/tests/test_sec_sodium: LDLIBS += $(SODIUM_LIBS)
