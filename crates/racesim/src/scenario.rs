//! (placeholder: filled in by the camera/scenarios issue)
