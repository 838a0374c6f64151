"""Wall data and dumps of finished runs -> pressure series, Maxwell-Boltzmann fits, figures."""
