//! The paper's solver: iterative rotation estimation and SVD translation estimation (Zhu, Xie & Li 2019)
