//! Accuracy metrics: validation mismatch (eqs. 39-42) and errors against the truth
