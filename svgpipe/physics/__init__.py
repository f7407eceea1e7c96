"""svgpipe.physics: the physical core (imports nothing else of svgpipe; no files, no config, no printing).

- ``reference``: reference geometry/flow and the one reduced-time scaling s = u_inf t / b
- ``indicial``: Wagner / Kuessner indicial functions, their exact filters, Theodorsen C(k)
- ``gust``: the 1-cos gust of Eq. 4
- ``structure``: the 2-DOF heave-pitch structure of Eq. 1-3
- ``terms``: the term-name grammar of the SINDYc library
- ``rom``: the coupled structural-aerodynamic ROM (batched fast path + solve_ivp reference)
- ``potential_flow``: Lee-Price-Wong typical section, exact Wagner/Kuessner, rigid-airfoil gust lift
"""
