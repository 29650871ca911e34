# tools/tools.mk: the host tools' picture for tools/README.md (tsc-plot on the run fixture).

## tools-doc: regenerate tools/doc/tsc-plot-fixture.png from the synthetic run fixture
.PHONY: tools-doc
tools-doc:
	$(PY) tests/python/runfixture.py $(OUT)/tools-fixture
	$(PY) -m tsc_tools.plot $(OUT)/tools-fixture -o tools/doc/tsc-plot-fixture.png --size 1350x450
