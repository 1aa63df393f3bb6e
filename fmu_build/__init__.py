"""Building the FMUs, one module per job (``build_fmu.py`` is the command line over them):

- ``sources``: what the FMUs are built from (the slave scripts, the model package, the
  variable declarations);
- ``build``: the FMUs packaged by pythonfmu, with the project's FMI runtime and the
  plant's compiled step put in;
- ``standalone``: the standalone FMUs, compiled from C alone (the FMI layer in
  ``fmu_src/fmi2_native`` and each model's C), no Python inside; by default into the Python
  FMUs' folder's ``c/``;
- ``manifest``: a build folder's record of the sources its FMUs were built from, so that
  they are reused while those are unchanged, and no file the build did not write is
  overwritten;
- ``documentation``: each FMU's documentation/index.html and its icon, model.png;
- ``variables_doc``: docs/variables.md, generated from the declarations.

A builder of another kind of FMU is a module of its own here, beside ``build``.
"""
