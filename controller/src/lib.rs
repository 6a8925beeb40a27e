//! Grid driver and FPS control software (filled by the controller issue).
