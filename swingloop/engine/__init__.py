"""The engines that drive the compiled pieces: the in-process step engine's driver, the
whole-trajectory engine, the lanes and the choice between them."""
