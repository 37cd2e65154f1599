"""Time integration: the dynamic set-up of one speed, the condensed Newmark–Newton step,
the contact-event sub-steps, the run schedule (transient, steady-state test, record),
the lock-step batch of speeds and its compiled steps, and the periodic steady state.
"""
