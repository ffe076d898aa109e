"""Finite-element simulator of the beak (issue 3): FE beam, servo, contact, sensors."""
