//! The optical-axis virtual-line constraint: line fit, residuals, simulation of the paper's data collection
