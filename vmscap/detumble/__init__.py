"""Detumbling the captured satellite within the hardware's limits: the laws, the base's actuation and the
result they share."""
