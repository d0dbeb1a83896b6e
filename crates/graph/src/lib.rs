//! The frame graph: frames, links (fixed, unknown, joint-driven chains, measured), path composition
