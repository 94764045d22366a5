"""EDS export of the drives' object dictionary, read back by canopen.import_od (an independent
reader)."""

from __future__ import annotations

import configparser

import canopen
import pytest
from canopen import objectdictionary as od

from powerball_pin.can.object_dictionary import drive_object_dictionary
from powerball_pin.cli import main
from powerball_pin.export.eds import eds_text, write_eds


def _entries(dictionary):
    """Everything a master uses, per (index, subindex)."""
    entries = {}
    for index in dictionary.indices:
        obj = dictionary[index]
        members = [obj] if isinstance(obj, od.ODVariable) else [obj[s] for s in obj.subindices]
        for v in members:
            entries[(v.index, v.subindex)] = (
                type(obj).__name__,
                obj.name,
                v.name,
                v.data_type,
                v.access_type,
                v.default,
                v.pdo_mappable,
                v.unit,
                v.min,
                v.max,
            )
    return entries


@pytest.mark.parametrize("node_id", [3, 8])
def test_canopen_reads_the_eds_back_identically_for_any_node(tmp_path, node_id):
    original = drive_object_dictionary(3)
    path = write_eds(
        original, tmp_path / "powerball_drive.eds", product_name="Powerball LWA 4P drive module"
    )
    read = canopen.import_od(str(path), node_id)
    expected = _entries(
        drive_object_dictionary(node_id)
    )  # the COB-IDs follow the node id ($NODEID)
    assert _entries(read) == expected
    assert len(expected) > 70
    assert read.device_information.allowed_baudrates == {original.bitrate}
    assert read.device_information.product_name == "Powerball LWA 4P drive module"
    assert read.device_information.nr_of_RXPDO == 2 and read.device_information.nr_of_TXPDO == 2


def test_eds_sections_follow_cia_306(tmp_path):
    text = eds_text(drive_object_dictionary(5), product_name="drive")
    assert text == eds_text(
        drive_object_dictionary(7), product_name="drive"
    )  # node independent, no dates
    ini = configparser.RawConfigParser()
    ini.optionxform = str
    ini.read_string(text)
    assert (
        ini.get("MandatoryObjects", "1") == "0x1000"
        and ini.get("MandatoryObjects", "2") == "0x1001"
    )
    manufacturer = [
        ini.get("ManufacturerObjects", str(i + 1))
        for i in range(ini.getint("ManufacturerObjects", "SupportedObjects"))
    ]
    assert manufacturer == ["0x200E"]
    listed = sum(ini.getint(group, "SupportedObjects")
                 for group in ("MandatoryObjects", "OptionalObjects", "ManufacturerObjects"))
    assert listed == len([s for s in ini.sections() if len(s) == 4 and s not in ("Comments",)])
    assert ini.get("1800sub1", "DefaultValue") == "$NODEID+0x80000180"
    assert ini.get("60C2sub2", "DefaultValue") == "-3"  # interpolation time index 10^-3 s, signed
    assert ini.get("1600", "SubNumber") == "9" and ini.get("1600", "ObjectType") == "0x9"


def test_cli_writes_the_eds(tmp_path, capsys):
    path = tmp_path / "drive.eds"
    assert main(["export", "eds", "-o", str(path)]) == 0
    assert "wrote" in capsys.readouterr().out
    assert _entries(canopen.import_od(str(path), 4)) == _entries(drive_object_dictionary(4))
