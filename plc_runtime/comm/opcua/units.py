"""Engineering units for OPC UA: the tag's unit text -> ``EUInformation`` with a UNECE code.

OPC UA Part 8 (5.6.3) takes units from UN/CEFACT Recommendation 20: ``NamespaceUri`` is the
CEFACT URI and ``UnitId`` the common code packed into an Int32, one byte per character,
first character highest. A unit text that is not in the table below still gets an
``EUInformation`` with its text as the display name and ``UnitId`` -1 ("no code"), as the
specification allows. Pure: no I/O.
"""

from __future__ import annotations

from asyncua import ua

__all__ = ["CEFACT_URI", "UNECE_UNITS", "eu_information", "unece_code", "unit_id"]

CEFACT_URI = "http://www.opcfoundation.org/UA/units/un/cefact"

# common code, display name, description (names as in UN/CEFACT Rec 20)
_TABLE: tuple[tuple[tuple[str, ...], str, str, str], ...] = (
    (("L/min", "l/min"), "L2", "l/min", "litre per minute"),
    (("L/s", "l/s"), "G51", "l/s", "litre per second"),
    (("m3/h", "m³/h"), "MQH", "m³/h", "cubic metre per hour"),
    (("L", "l"), "LTR", "l", "litre"),
    (("mL", "ml"), "MLT", "ml", "millilitre"),
    (("m3", "m³"), "MTQ", "m³", "cubic metre"),
    (("bar",), "BAR", "bar", "bar [unit of pressure]"),
    (("mbar",), "MBR", "mbar", "millibar"),
    (("Pa",), "PAL", "Pa", "pascal"),
    (("kPa",), "KPA", "kPa", "kilopascal"),
    (("MPa",), "MPA", "MPa", "megapascal"),
    (("psi",), "PS", "psi", "pound-force per square inch"),
    (("%",), "P1", "%", "percent"),
    (("km/h",), "KMH", "km/h", "kilometre per hour"),
    (("m/s",), "MTS", "m/s", "metre per second"),
    (("m",), "MTR", "m", "metre"),
    (("cm",), "CMT", "cm", "centimetre"),
    (("mm",), "MMT", "mm", "millimetre"),
    (("km",), "KMT", "km", "kilometre"),
    (("m2", "m²"), "MTK", "m²", "square metre"),
    (("ha",), "HAR", "ha", "hectare"),
    (("ms",), "C26", "ms", "millisecond"),
    (("s",), "SEC", "s", "second [unit of time]"),
    (("min",), "MIN", "min", "minute [unit of time]"),
    (("h",), "HUR", "h", "hour"),
    (("Hz",), "HTZ", "Hz", "hertz"),
    (("rpm", "r/min", "1/min"), "RPM", "r/min", "revolutions per minute"),
    (("°C", "degC"), "CEL", "°C", "degree Celsius"),
    (("K",), "KEL", "K", "kelvin"),
    (("V",), "VLT", "V", "volt"),
    (("A",), "AMP", "A", "ampere"),
    (("W",), "WTT", "W", "watt"),
    (("kW",), "KWT", "kW", "kilowatt"),
    (("N",), "NEW", "N", "newton"),
    (("kg",), "KGM", "kg", "kilogram"),
    (("g",), "GRM", "g", "gram"),
)

UNECE_UNITS: dict[str, tuple[str, str, str]] = {
    alias: (code, display, desc) for aliases, code, display, desc in _TABLE for alias in aliases
}


def unit_id(code: str) -> int:
    """The Int32 UnitId of a UNECE common code (Part 8, 5.6.3)."""
    value = 0
    for ch in code[:4]:
        value = (value << 8) | ord(ch)
    return value


def unece_code(unit: str) -> str | None:
    """The UNECE common code of a unit text, or None when the table has none."""
    entry = UNECE_UNITS.get(unit.strip())
    return entry[0] if entry else None


def eu_information(unit: str) -> ua.EUInformation:
    """The EUInformation for a tag's unit text."""
    text = unit.strip()
    entry = UNECE_UNITS.get(text)
    if entry is None:
        return ua.EUInformation(
            NamespaceUri=CEFACT_URI,
            UnitId=-1,
            DisplayName=ua.LocalizedText(text),
            Description=ua.LocalizedText(text),
        )
    code, display, desc = entry
    return ua.EUInformation(
        NamespaceUri=CEFACT_URI,
        UnitId=unit_id(code),
        DisplayName=ua.LocalizedText(display),
        Description=ua.LocalizedText(desc),
    )
