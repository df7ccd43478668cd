"""Design: objectives and constraints as pieces, optimisation (IPOPT), the design kernel, motion plans."""
