"""The defaults a user meets, defined once: every command, :mod:`avc.api` and ``avc run`` read them
from here (the control design's own defaults are :data:`avc.tuning.defaults.DESIGN`, which take
the loop's sample time and disturbance from this module).

No imports: the command line reads this module to print its help.

References
----------
Thesis Table 11 (Rayleigh damping), Sections 3.3 and 3.2.1 (the 45 Hz - 2 kHz band, 2000 points,
Figure 53), 3.6.2.2 (the 8 V step disturbance), 3.6.3 (20 us samples, 10,000 steps, eqs. 3.15-3.19).
"""

#: Rayleigh damping ``(alpha_M in 1/s, beta_K in s)`` of Table 11: the model's damping unless a
#: command, function or model file says otherwise.
RAYLEIGH = (4.5, 2.25e-6)
#: The identification band (Hz) and the number of log-spaced frequencies of a frequency response.
BAND_HZ = (45.0, 2000.0)
FRF_POINTS = 2000
#: The sampled loop: sample time (s), also the loop delay of the continuous design.
SAMPLE_S = 20e-6
#: Step disturbance on the actuator (V).
STEP_VOLTS = 8.0
#: Simulated samples and modes of the modal path.
SIM_STEPS = 10_000
SIM_MODES = 40
SIM_METHOD = "modal"
#: The sampled controller: ``tustin``, the continuous controller's realisation discretised by
#: Tustin's rule (``avc.tuning.sampled.SampledController``, the loop the design constrains); a PD
#: may also run the textbook ``backward`` difference or eq. 3.17 as printed (``thesis``) of
#: ``avc.simulate.DiscretePD``. And the sensor polarity (the sign that makes the actuator -> sensor
#: static gain positive, so that ``u = -C y`` is negative feedback).
LAW = "tustin"
POLARITY = "positive"
#: Settling band of Table 22 (absolute, V).
SETTLING_BAND_V = 70e-3
