# proto/: the DBC, the generated tables and the table-driven codec.
PROTO_GEN_H := $(BUILD)/gen/tsc_proto.h
PROTO_GEN_C := $(BUILD)/gen/tsc_proto.c
GEN_HEADERS += $(PROTO_GEN_H)
PROTO_SRCS := proto/tsc_codec.c $(PROTO_GEN_C)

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
