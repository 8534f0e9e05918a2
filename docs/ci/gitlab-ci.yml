# auv-cosim check of your controller FMU: copy into your .gitlab-ci.yml. Set the CI/CD variable AUV_COSIM_SOURCE to
# where pip installs auv-cosim from (a git URL such as git+https://example.org/you/auv-cosim.git, or a path), and
# the variables below to your controller (here: the pythonfmu template of docs/templates/pythonfmu as controller.py).
auv-cosim-check:
  image: python:3.11                 # has gcc, which auv-cosim build needs
  variables:
    CONTROLLER_SOURCE: controller.py # built with pythonfmu below; an FMU from another tool: drop that line
    CONTROLLER_FMU: build/Controller.fmu
    PLANE: steering                  # or diving
  script:
    - python -m pip install "$AUV_COSIM_SOURCE" pythonfmu
    - auv-cosim build --out fmus
    - pythonfmu build -f "$CONTROLLER_SOURCE" -d build --no-external-tool
    - auv-cosim check "$CONTROLLER_FMU" --plane "$PLANE" --fmus fmus --junit check/junit.xml --out check
      --against sta --waive validate_fmu --waive calling_sequence
  artifacts:
    when: always
    paths:
      - check/
    reports:
      junit: check/junit.xml
