"""The robot model as a local HTTP/JSON service (``powerball serve``), for other languages and the
browser.

One process holds one model (a snapshot, swapped whole on ``--watch``: :mod:`.state`) and answers
FK, frame Jacobians, IK (every solution, or the nearest to a previous configuration), batch FK /
IK, deflection under load and its compensation, joint limits, the model (YAML, JSON) and its URDF
(:mod:`.operations`, through the package's public Python API), over tornado (:mod:`.app`,
:mod:`.server`), with an OpenAPI document (:mod:`.openapi`) and a browser page (:mod:`.page`).
Loopback only unless a bearer token is given. docs/service.md describes the endpoints, the
limits and the choices. Importing this package loads none of its modules::

    from powerball_pin.service.server import serve
    serve("calibrated.yaml", port=8765, watch=True)
"""
