"""Pick-and-place trials (the correspondence seed's Table IV): the referee, simulated teleoperators, the runner."""
