"""NECromancer models for UvU: OwO, TAT, the zero-pad baseline and the evaluator."""
