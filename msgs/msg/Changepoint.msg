# One evaluation of a changepoint detector on one signal component.

# Simulation time of the step (sim time seconds = environment step).
builtin_interfaces/Time stamp
# Environment step of the last sample the detector has seen.
uint64 step
# Detector name, e.g. "page_hinkley", "cusum", "bocpd".
string detector
# Signal component, e.g. "forward_model_error", "reward_model_error", "colour_histogram/green".
string component
# Detector statistic after this sample (unitless, compared against threshold).
float64 score
float64 threshold
# True when score crossed threshold at this step: a change is declared.
bool detected
