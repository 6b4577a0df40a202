"""Study definitions: study files and their schema (definition, fields, settings, criteria), the input axes
and the designs registry (grid, lhs, sobol). Bottom floor of the study pipeline: imports no runs, analysis
or report module."""
