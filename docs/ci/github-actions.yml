# auv-cosim check of your controller FMU on every push: copy to .github/workflows/auv-cosim-check.yml of your
# repository. Set the repository variable AUV_COSIM_SOURCE to where pip installs auv-cosim from (a git URL such as
# git+https://example.org/you/auv-cosim.git, or a path), and CONTROLLER_SOURCE, CONTROLLER_FMU and PLANE below to
# your controller (here: the pythonfmu template of docs/templates/pythonfmu, copied to controller.py).
name: auv-cosim check
on: [push, pull_request]
env:
  AUV_COSIM_SOURCE: ${{ vars.AUV_COSIM_SOURCE }}
  CONTROLLER_SOURCE: controller.py   # built with pythonfmu below; an FMU from another tool: drop that step
  CONTROLLER_FMU: build/Controller.fmu
  PLANE: steering                    # or diving
jobs:
  check:
    runs-on: ubuntu-latest           # Python, gcc and 2 cores: the default matrix takes a few minutes
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: install auv-cosim and build its FMUs and systems (about 1.5 min)
        run: |
          python -m pip install "$AUV_COSIM_SOURCE" pythonfmu
          auv-cosim build --out fmus
      - name: build the controller FMU
        run: pythonfmu build -f "$CONTROLLER_SOURCE" -d build --no-external-tool
      - name: check it (exit 1 fails the job when a criterion fails)
        run: >
          auv-cosim check "$CONTROLLER_FMU" --plane "$PLANE" --fmus fmus
          --junit check/junit.xml --out check --against sta
          --waive validate_fmu --waive calling_sequence
      - name: keep the JUnit XML, the summary and the plot of the worst run
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: auv-cosim-check
          path: check/
