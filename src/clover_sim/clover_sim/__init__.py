"""The CLOVER paper's dynamical model and a virtual robot that speaks the real wire protocol."""
