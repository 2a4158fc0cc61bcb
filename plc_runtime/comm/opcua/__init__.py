"""OPC UA over the tag table (asyncua 2.1).

``server`` (the ``CommServer``), ``model`` (the information model), ``publish`` (values to
nodes), ``gate`` (client writes and method calls to the gateway), ``session`` (asyncua's
internal server routed through the gate), ``access`` (users and roles), ``security`` and
``trust`` (endpoints, certificates), ``transport`` (a bounded TCP transport), ``history``
(HistoryRead storage), ``units`` (engineering units) and ``aspace`` (the standard address
space cache).
"""
