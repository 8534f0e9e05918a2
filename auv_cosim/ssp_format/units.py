"""Units of connections: the SSP 1.0 / FMI 2.0 unit model, checks and conversions.

A unit is its exponents of the SI base units kg, m, s, A, K, mol, cd and rad, with a factor
and an offset: value in base units = factor * value + offset (ssc:BaseUnit of SSP 1.0, the
same as FMI 2.0's BaseUnit). Two units are compatible when every exponent is equal (rad counts
as its own exponent, as both standards define it); a value then converts from unit a to unit b as
    b_value = (a.factor * a_value + a.offset - b.offset) / b.factor.

A connection carries a value from its start FMU variable through its start connector, across
the connection, into its end connector and end FMU variable. Each hop is a linear map
(factor, offset); compose() folds them into the one (factor, offset) the master applies
(value * factor + offset). An ssc:LinearTransformation applies after the unit conversion across
the connection, on the value already in the end connector's unit (SSP 1.0, SystemStructureCommon.xsd,
LinearTransformation/@factor); with suppressUnitConversion="true" it applies instead of it.

Where the units come from: an SSD connector's unit (ssc:Real/@unit) must name a unit of the SSD's
ssd:Units; a connector without one has the unit of its FMU variable (SSD 1.0 schema, ssc:Real/@unit).
An FMU variable's unit is its own unit attribute or its declared type's, defined by the FMU's
UnitDefinitions; an FMU unit without a BaseUnit is known by name only (compatible with the same
name, no conversion).

Generic variables: a variable whose FMU unit is dimensionless (every exponent 0, factor 1, offset 0,
e.g. "1") is generic, as the project's controllers are (their inputs x1.. take the states of any
plant, their command u drives any actuator): its SSD connector may declare any unit, which the
variable then takes without conversion, and the connection is checked with that unit. A generic
variable whose connector declares no unit has no unit to check (a connection to it is neither
checked nor converted); a connector that declares a dimensionless unit is dimensionless, and connects
to dimensionless units only. So an SSD pins a generic variable's unit by declaring it on the connector.
"""
from dataclasses import dataclass

from auv_cosim.ssp_format.archive import SspError

BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
IDENTITY = (1.0, 0.0)  # (factor, offset) of the map x -> x


@dataclass(frozen=True)
class Unit:
    name: str
    exponents: tuple | None  # exponent of each of BASE_UNITS; None when the definition gives no base units
    factor: float = 1.0  # value in base units = factor * value + offset, factor != 0
    offset: float = 0.0

    @property
    def dimensionless(self):
        return self.exponents == (0,) * len(BASE_UNITS) and self.factor == 1.0 and self.offset == 0.0

    def describe(self):
        """The unit and its base-unit exponents, e.g. "'m/s' (m^1 s^-1)"."""
        if self.exponents is None:
            return f"{self.name!r} (no base units given)"
        powers = " ".join(f"{base}^{power}" for base, power in zip(BASE_UNITS, self.exponents) if power)
        scale = "" if (self.factor, self.offset) == IDENTITY else f", factor {self.factor!r}, offset {self.offset!r}"
        return f"{self.name!r} ({powers or 'dimensionless'}{scale})"


def compose(outer, inner):
    """The map x -> outer(inner(x)) of two maps (factor, offset)."""
    if inner == IDENTITY:
        return outer
    if outer == IDENTITY:
        return inner
    return outer[0] * inner[0], outer[0] * inner[1] + outer[1]


def compatible(a, b):
    """True when values convert between the units a and b (equal exponents, or equal names without base units)."""
    if a.exponents is None or b.exponents is None:
        return a.name == b.name
    return a.exponents == b.exponents


def conversion(a, b):
    """(factor, offset) converting a value in unit a to unit b; both must be compatible."""
    if (a.factor, a.offset) == (b.factor, b.offset) or a.exponents is None or b.exponents is None:
        return IDENTITY
    return a.factor / b.factor, (a.offset - b.offset) / b.factor


def _number(text, what, parse):
    try:
        return parse(text)
    except (TypeError, ValueError):
        raise SspError(f"{what} = {text!r} is not a number") from None


def ssd_units(root, namespaces, label):
    """{name: Unit} of the ssd:Units of an SSD root element."""
    units = {}
    for element in root.findall("ssd:Units/ssc:Unit", namespaces):
        name = element.get("name")
        base = element.find("ssc:BaseUnit", namespaces)
        what = f"{label}: ssd:Units unit {name!r}"
        exponents = tuple(_number(base.get(b, "0"), f"{what} {b}", int) for b in BASE_UNITS)
        factor = _number(base.get("factor", "1"), f"{what} factor", float)
        if factor == 0.0 or factor != factor or abs(factor) == float("inf"):
            raise SspError(f"{what} factor = {factor!r} must be a finite number other than 0")
        units[name] = Unit(name, exponents, factor, _number(base.get("offset", "0"), f"{what} offset", float))
    return units


def fmu_units(model_description):
    """{name: Unit} of an FMU's UnitDefinitions (fmpy's ModelDescription)."""
    units = {}
    for unit in model_description.unitDefinitions:
        base = unit.baseUnit
        if base is None:
            units[unit.name] = Unit(unit.name, None)
        else:
            units[unit.name] = Unit(unit.name, tuple(int(getattr(base, b)) for b in BASE_UNITS),
                                    float(base.factor), float(base.offset))
    return units


def variable_unit(variable, units):
    """The Unit of an FMU variable (its unit attribute, else its declared type's), or None without one."""
    name = variable.unit or (variable.declaredType.unit if variable.declaredType is not None else None)
    if not name:
        return None
    return units.get(name, Unit(name, None))


def connector_side(connector_unit, fmu_unit, where):
    """(the unit a connector's value is in, (factor, offset) from its FMU variable's value to it).

    connector_unit: the Unit the SSD connector declares, or None; fmu_unit: the FMU variable's, or None.
    """
    if connector_unit is None:
        return (None if fmu_unit is not None and fmu_unit.dimensionless else fmu_unit), IDENTITY
    if fmu_unit is None or fmu_unit.dimensionless:
        return connector_unit, IDENTITY  # a generic variable takes its connector's unit
    if not compatible(fmu_unit, connector_unit):
        raise SspError(f"{where}: the connector's unit {connector_unit.describe()} does not convert to its FMU "
                       f"variable's unit {fmu_unit.describe()}")
    return connector_unit, conversion(fmu_unit, connector_unit)


def connection_map(start, end, transformation, suppress, where):
    """(factor, offset) from the start FMU variable's value to the end FMU variable's value.

    start, end: (connector unit or None, map from FMU variable to connector) of each end, from
    connector_side; transformation: the connection's (factor, offset) of ssc:LinearTransformation
    (IDENTITY without one); suppress: suppressUnitConversion.
    """
    (start_unit, from_start_variable), (end_unit, to_end_connector) = start, end
    across = IDENTITY
    if not suppress and start_unit is not None and end_unit is not None:
        if not compatible(start_unit, end_unit):
            raise SspError(f"{where}: incompatible units: start {start_unit.describe()}, end {end_unit.describe()}")
        across = conversion(start_unit, end_unit)
    to_end_variable = (1.0 / to_end_connector[0], -to_end_connector[1] / to_end_connector[0]) \
        if to_end_connector != IDENTITY else IDENTITY
    return compose(to_end_variable, compose(transformation, compose(across, from_start_variable)))
