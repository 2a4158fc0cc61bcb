"""Modbus TCP over the tag table (pymodbus 3.16).

``server`` (the ``CommServer``), ``regmap`` (the address map and request checks), ``codec``
(IEC values <-> registers), ``image`` (a table's registers from one snapshot) and ``tcp``
(pymodbus's TCP server with the request gate, connection limit and idle timeout).
"""
