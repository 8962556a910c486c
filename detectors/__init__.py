"""Baseline fault detectors for ema-env behind one causal interface (`detectors.base.Detector`), built on
`ema_env` and never imported by it: the sanity rows (`detectors.sanity`), the model residuals
(`detectors.residual`), CUSUM on them (`detectors.cusum`) and window features with a classifier
(`detectors.features`). Each registers a short name in the entry-point group ``ema_env.detectors``."""
