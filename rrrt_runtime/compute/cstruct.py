"""ctypes mirrors of C structs, read from the C source itself: a struct's layout is written once, in C."""
import ctypes
import re
from typing import Any

#: ctypes of the scalar field types; every pointer (a `*` or a function-pointer typedef) is c_void_p.
#: (The type quoted: on Python 3.11 _SimpleCData is not subscriptable at run time.)
SCALARS: dict[str, "type[ctypes._SimpleCData[Any]]"] = {"int": ctypes.c_int, "long": ctypes.c_long, "double": ctypes.c_double}


def structure(source: str, name: str) -> type[ctypes.Structure]:
    """A ctypes.Structure with the fields of `typedef struct { ... } name;` in the C `source`, in order.

    A field's type is a scalar of SCALARS or a pointer; ValueError for the struct missing or any other type."""
    body = re.search(r"typedef struct \{(.*?)\}\s*" + re.escape(name) + r"\s*;", source, re.S)
    if body is None:
        raise ValueError(f"no `typedef struct {{ ... }} {name};` in the C source")
    function_pointers = set(re.findall(r"typedef\s[^;(]*\(\s*\*\s*(\w+)\s*\)", source))
    fields: list[tuple[str, type[ctypes._SimpleCData[Any]]]] = []
    for declaration in re.sub(r"/\*.*?\*/|//[^\n]*", "", body.group(1), flags=re.S).split(";"):
        if not declaration.strip():
            continue
        words = re.fullmatch(r"\s*(?:const\s+)?(\w+)\s+(.+?)\s*", declaration, re.S)
        if words is None:
            raise ValueError(f"struct {name}: cannot read the declaration {declaration.strip()!r}")
        base, declarators = words.groups()
        for declarator in declarators.split(","):
            field = declarator.strip().lstrip("*").strip()
            if "*" in declarator or base in function_pointers:
                fields.append((field, ctypes.c_void_p))
            elif base in SCALARS and re.fullmatch(r"\w+", field):
                fields.append((field, SCALARS[base]))
            else:
                raise ValueError(f"struct {name}: field {declarator.strip()!r} of type {base!r}; expected a pointer "
                                 f"or one of {', '.join(SCALARS)}")
    return type(name, (ctypes.Structure,), {"_fields_": fields, "__doc__": f"The C struct {name}, read from its source."})
