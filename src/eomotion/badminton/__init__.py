"""The badminton scenario: shuttle flights, vision and interception estimates, the rally."""
