"""Checks the Fortran modules ifpm and ifpm_mpi against the C headers they bind.

usage: check_fortran_interface.py INCLUDE_DIR IFPM_F90 [IFPM_MPI_F90]

INCLUDE_DIR is include/ifpm (its *.h and *.h.in files are read), IFPM_F90 is
bindings/fortran/ifpm.f90, IFPM_MPI_F90 bindings/fortran/ifpm_mpi.f90. Each IFPM_API and
IFPM_MPI_API declaration in the headers sits on one line (the headers' rule, as FFTW keeps its
own for fftw3.f03), which is what makes this check mechanical. The IFPM_API declarations are checked against IFPM_F90; when IFPM_MPI_F90 is
given, the IFPM_MPI_API ones (ifpm_mpi.h) against it too, by the same rules, except that the
enum constants are left to IFPM_F90 (the module ifpm_mpi uses ifpm) and that a function taking
an MPI_Comm needs no interface: a C MPI_Comm has no Fortran type (OpenMPI's is a pointer,
MPICH's an int), so the header must declare instead its twin <name>_fcomm taking an MPI_Fint
there, which is bound like any other function. For every

- IFPM_API function: the module needs an interface `bind(C, name="<c name>")` under the same
  name, with the same number of arguments, each C scalar passed by value with its kind
  (int, unsigned and enums: c_int; size_t: c_size_t; double: c_double), each C pointer as a
  type(c_ptr) (type(c_funptr) for a function pointer) by value or as a variable by reference,
  and the same result (void: a subroutine; a pointer: type(c_ptr) or type(c_funptr));
- IFPM_API extern variable: a bind(C) module variable of the same name, type(c_ptr);
- IFPM_* enum constant: an integer(c_int) parameter of the same name and value.

A bind(C, name=...) interface with no C function behind it is an error too.
Exit status 0 if all match; 1, with one line per problem, if not; 2 on a usage error.
"""
import ast
import pathlib
import re
import sys

# Fortran kind of a C scalar passed by value (enums: c_int) ...
SCALAR_KINDS = {"int": "c_int", "unsigned": "c_int", "unsigned int": "c_int",
                "double": "c_double", "size_t": "c_size_t", "MPI_Fint": "c_int"}
# ... and the Fortran type of what a C pointer passed by reference points to. Pointers to
# anything else (handles, type objects) are type(c_ptr), value.
POINTEE_TYPES = {"char": "character(kind=c_char)", "double": "real(c_double)",
                 "int": "integer(c_int)", "unsigned": "integer(c_int)",
                 "size_t": "integer(c_size_t)"}


# ---- C headers

def strip_c_comments(text):
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    return re.sub(r"//[^\n]*", " ", text)


def eval_c_integer(expression):
    """Value of a constant like 0, 1u << 3 or (1 | 2); None if it is anything else."""
    python = re.sub(r"\b(\d+)[uUlL]*\b", r"\1", expression.strip())
    try:
        tree = ast.parse(python, mode="eval")
    except SyntaxError:
        return None
    allowed = (ast.Expression, ast.BinOp, ast.UnaryOp, ast.Constant, ast.LShift, ast.BitOr,
               ast.Add, ast.Sub, ast.USub)
    if not all(isinstance(node, allowed) for node in ast.walk(tree)):
        return None
    if any(isinstance(node, ast.Constant) and type(node.value) is not int
           for node in ast.walk(tree)):
        return None
    return eval(compile(tree, "<enum>", "eval"))  # only integer arithmetic is left


def c_type_of(declaration, named=True):
    """('double', True) for 'const double *x': the type without qualifiers and argument name,
    and whether it is a pointer."""
    pointer = "*" in declaration or "[" in declaration
    words = re.findall(r"[A-Za-z_]\w*", declaration)
    words = [w for w in words if w not in ("const", "volatile", "restrict", "struct", "enum")]
    if named and len(words) > 1:
        words = words[:-1]
    # A pointer to pointers (const char *const *keys) points to C addresses: type(c_ptr) x(*).
    suffix = " *" if declaration.count("*") >= 2 else ""
    return " ".join(words) + suffix, pointer


class CHeaders:
    def __init__(self, include_dir, macro="IFPM_API"):
        self.functions = {}   # name -> (return (type, pointer), [(type, pointer, text), ...])
        self.variables = []   # names of IFPM_API extern variables
        self.constants = {}   # IFPM_* enum constant -> value
        self.enum_types = set()
        self.function_types = set()  # typedef'd function types (pointers to them are c_funptr)
        self.problems = []
        self.macro = macro  # the export macro of the declarations read: IFPM_API or IFPM_MPI_API
        paths = sorted(include_dir.glob("*.h")) + sorted(include_dir.glob("*.h.in"))
        if not paths:
            self.problems.append(f"no headers in {include_dir}")
        for path in paths:
            self._read(path)

    def _read(self, path):
        text = strip_c_comments(path.read_text(encoding="utf-8"))
        for body, typedef_name in re.findall(r"enum\s*\w*\s*\{(.*?)\}\s*(\w*)\s*;", text, re.S):
            if typedef_name:
                self.enum_types.add(typedef_name)
            self._read_enum(path, body)
        for name in re.findall(r"^\s*typedef\s+[^;{]*?\b(\w+)\s*\([^;]*\)\s*;", text, re.M):
            self.function_types.add(name)
        for line in text.splitlines():
            match = re.match(rf"\s*{self.macro}\s+(.*?)\s*;\s*$", line)
            if match:
                self._read_declaration(path, match.group(1))
            elif re.match(rf"\s*{self.macro}\b", line):
                self.problems.append(f"{path.name}: {self.macro} declaration not on one line: "
                                     f"{line.strip()}")

    def _read_enum(self, path, body):
        next_value = 0
        for entry in filter(None, (e.strip() for e in body.split(","))):
            name, _, expression = (part.strip() for part in entry.partition("="))
            value = eval_c_integer(expression) if expression else next_value
            if value is None:
                self.problems.append(f"{path.name}: cannot evaluate {name} = {expression}")
                continue
            self.constants[name] = value
            next_value = value + 1

    def _read_declaration(self, path, declaration):
        if re.match(r"extern\b", declaration):
            self.variables.append(re.findall(r"\w+", declaration)[-1])
            return
        match = re.match(r"(?P<ret>.+?)\b(?P<name>ifpm_\w+)\s*\((?P<args>.*)\)$", declaration)
        if not match:
            self.problems.append(f"{path.name}: cannot parse {self.macro} {declaration};")
            return
        args = [a.strip() for a in match.group("args").split(",")]
        if args in ([""], ["void"]):
            args = []
        self.functions[match.group("name")] = (
            c_type_of(match.group("ret"), named=False), [c_type_of(a) + (a,) for a in args])


# ---- Fortran module

def fortran_statements(text):
    """Statements of free-form source, comments removed, continuations joined, lower case."""
    statements, pending = [], ""
    for raw in text.splitlines():
        line, quote = "", None
        for char in raw:  # drop a '!' comment unless the '!' is inside a string
            if quote:
                quote = None if char == quote else quote
            elif char in "'\"":
                quote = char
            elif char == "!":
                break
            line += char
        line = line.strip()
        if pending and line.startswith("&"):
            line = line[1:]
        if line.endswith("&"):
            pending += line[:-1]
            continue
        statement = (pending + line).strip()
        pending = ""
        if statement:
            statements.append(statement)
    return statements


def split_top_level(text):
    """Split on commas outside parentheses."""
    parts, depth, current = [], 0, ""
    for char in text:
        if char == "," and depth == 0:
            parts.append(current.strip())
            current = ""
            continue
        depth += (char == "(") - (char == ")")
        current += char
    if current.strip():
        parts.append(current.strip())
    return parts


BIND_NAME = re.compile(r"bind\s*\(\s*c\s*,\s*name\s*=\s*[\"'](\w+)[\"']\s*\)", re.I)
PROCEDURE = re.compile(r"^(?:[\w\s(),=]*?\s)?(function|subroutine)\s+(\w+)\s*\(([^)]*)\)(.*)$",
                       re.I)
DECLARATION = re.compile(r"^(type|integer|real|character|logical|complex)\s*(\([^)]*\))?"
                         r"\s*(,.*?)?::(.*)$", re.I)


class FortranDummy:
    def __init__(self, type_spec, attributes, entity):
        self.type_spec = type_spec  # e.g. 'type(c_ptr)', 'real(c_double)'
        self.value = re.search(r"\bvalue\b", attributes) is not None
        self.array = "(" in entity or re.search(r"\bdimension\b", attributes) is not None


class FortranModule:
    def __init__(self, path):
        self.interfaces = {}  # bind name -> (fortran name, kind, [dummy names], result, dummies)
        self.variables = {}   # bind name -> type spec
        self.parameters = {}  # upper-case name -> (type spec, value or None)
        self._read(path.read_text(encoding="utf-8"))

    def _read(self, text):
        procedure = None
        for statement in fortran_statements(text):
            lower = statement.lower()
            if procedure is not None:
                if re.match(r"end\s*(function|subroutine)\b", lower):
                    self._close(procedure)
                    procedure = None
                else:
                    self._declare(procedure["dummies"], lower)
                continue
            match = PROCEDURE.match(lower)
            if match and not lower.startswith("end"):
                bind = BIND_NAME.search(match.group(4))
                result = re.search(r"result\s*\(\s*(\w+)\s*\)", match.group(4))
                name = match.group(2)
                procedure = {
                    "bind": bind.group(1) if bind else None, "name": name,
                    "kind": match.group(1), "args": [a.strip() for a in
                                                     match.group(3).split(",") if a.strip()],
                    "result": result.group(1) if result else name, "dummies": {}}
                continue
            declaration = DECLARATION.match(lower)
            if not declaration:
                continue
            type_spec = re.sub(r"\s", "", declaration.group(1) + (declaration.group(2) or ""))
            attributes = declaration.group(3) or ""
            bind = BIND_NAME.search(statement)  # bind names keep their case
            if bind:
                self.variables[bind.group(1)] = type_spec
            if re.search(r"\bparameter\b", attributes):
                for entity in split_top_level(declaration.group(4)):
                    name, _, value = (part.strip() for part in entity.partition("="))
                    literal = re.fullmatch(r"([+-]?\d+)(_\w+)?", value)
                    self.parameters[name.upper()] = (type_spec,
                                                     int(literal.group(1)) if literal else None)

    @staticmethod
    def _declare(dummies, statement):
        declaration = DECLARATION.match(statement)
        if not declaration:
            return
        type_spec = re.sub(r"\s", "", declaration.group(1) + (declaration.group(2) or ""))
        for entity in split_top_level(declaration.group(4)):
            name = re.match(r"\w+", entity).group(0)
            dummies[name] = FortranDummy(type_spec, declaration.group(3) or "", entity)

    def _close(self, procedure):
        if procedure["bind"]:
            self.interfaces[procedure["bind"]] = procedure


# ---- comparison

def check_argument(where, c_type, dummy, c_headers, is_result=False):
    """Problem with one argument (or the result) of an interface, or None.
    c_type is (type, pointer?) of the C declaration, dummy the Fortran declaration."""
    type_name, pointer = c_type
    if dummy is None:
        return f"{where}: not declared"
    if pointer:
        handle = "type(c_funptr)" if type_name in c_headers.function_types else "type(c_ptr)"
        if is_result or dummy.value:
            if dummy.type_spec != handle:
                return f"{where}: C {type_name} * is {dummy.type_spec}, expected {handle}"
            return None
        pointee = "type(c_ptr)" if type_name.endswith(" *") else POINTEE_TYPES.get(type_name)
        if pointee is None:
            return f"{where}: C {type_name} * must be {handle}, value"
        if dummy.type_spec != pointee:
            return f"{where}: C {type_name} * by reference is {dummy.type_spec}, " \
                   f"expected {pointee}"
        return None
    kind = "c_int" if type_name in c_headers.enum_types else SCALAR_KINDS.get(type_name)
    if kind is None:
        return f"{where}: no Fortran kind known for the C type '{type_name}'"
    wanted = ("real" if kind == "c_double" else "integer") + f"({kind})"
    if dummy.type_spec != wanted:
        return f"{where}: C {type_name} is {dummy.type_spec}, expected {wanted}"
    if not is_result and not dummy.value:
        return f"{where}: C {type_name} is passed by value: add the value attribute"
    return None


def takes_mpi_comm(c_args):
    return any(c_arg[:2] == ("MPI_Comm", False) for c_arg in c_args)


def check_fcomm_twin(name, c_args, c_headers):
    """Problem with the MPI_Fint twin that a function taking an MPI_Comm needs, or None."""
    twin = c_headers.functions.get(name + "_fcomm")
    if twin is None:
        return f"{name}: takes an MPI_Comm, which Fortran cannot pass: declare {name}_fcomm " \
               f"taking an MPI_Fint in its place"
    wanted = [("MPI_Fint", False) if c_arg[:2] == ("MPI_Comm", False) else c_arg[:2]
              for c_arg in c_args]
    if [twin_arg[:2] for twin_arg in twin[1]] != wanted or twin[0] != c_headers.functions[name][0]:
        return f"{name}_fcomm: must take the arguments of {name}, an MPI_Fint for the MPI_Comm"
    return None


def compare(c_headers, module, check_constants=True):
    problems = list(c_headers.problems)
    for name, (c_return, c_args) in sorted(c_headers.functions.items()):
        if takes_mpi_comm(c_args):
            problem = check_fcomm_twin(name, c_args, c_headers)
            if problem:
                problems.append(problem)
            if name in module.interfaces:
                problems.append(f"{name}: takes an MPI_Comm, which has no Fortran type: bind "
                                f"{name}_fcomm instead")
            continue
        interface = module.interfaces.get(name)
        if interface is None:
            problems.append(f"{name}: no Fortran interface with bind(C, name=\"{name}\")")
            continue
        if interface["name"] != name:
            problems.append(f"{name}: the Fortran interface is named {interface['name']}")
        if len(interface["args"]) != len(c_args):
            problems.append(f"{name}: {len(c_args)} arguments in C, "
                            f"{len(interface['args'])} in Fortran")
            continue
        for position, (c_arg, f_arg) in enumerate(zip(c_args, interface["args"]), 1):
            problem = check_argument(
                f"{name}: argument {position} ({c_arg[2]}; Fortran {f_arg})", c_arg[:2],
                interface["dummies"].get(f_arg), c_headers)
            if problem:
                problems.append(problem)
        is_void = c_return == ("void", False)
        if is_void != (interface["kind"] == "subroutine"):
            problems.append(f"{name}: C returns {'void' if is_void else c_return[0]}, "
                            f"Fortran has a {interface['kind']}")
        elif not is_void:
            problem = check_argument(f"{name}: result", c_return,
                                     interface["dummies"].get(interface["result"]), c_headers,
                                     is_result=True)
            if problem:
                problems.append(problem)
    for name in sorted(set(module.interfaces) - set(c_headers.functions)):
        problems.append(f"{name}: Fortran interface for a function that no header declares")
    for name in c_headers.variables:
        type_spec = module.variables.get(name)
        if type_spec is None:
            problems.append(f"{name}: no bind(C, name=\"{name}\") module variable")
        elif type_spec != "type(c_ptr)":
            problems.append(f"{name}: module variable is {type_spec}, expected type(c_ptr)")
    for name, value in sorted(c_headers.constants.items() if check_constants else ()):
        if not name.startswith("IFPM_"):
            continue
        if name not in module.parameters:
            problems.append(f"{name}: no integer(c_int), parameter in the module")
            continue
        type_spec, f_value = module.parameters[name]
        if type_spec != "integer(c_int)":
            problems.append(f"{name}: declared {type_spec}, expected integer(c_int)")
        if f_value != value:
            problems.append(f"{name}: {value} in C, {f_value} in Fortran")
    return problems


def check_module(include_dir, module_path, macro):
    """Number of problems of one module against the declarations marked by macro (printed)."""
    c_headers = CHeaders(include_dir, macro)
    module = FortranModule(module_path)
    problems = compare(c_headers, module, check_constants=macro == "IFPM_API")
    if not c_headers.functions:
        problems.append(f"no {macro} function in {include_dir}")
    for problem in problems:
        print(f"check_fortran_interface: {problem}")
    if problems:
        print(f"check_fortran_interface: {len(problems)} problem(s): {module_path} does not "
              f"match {include_dir}")
        return len(problems)
    constants = f"{len(c_headers.constants)} constants" if macro == "IFPM_API" else \
        "the constants left to module ifpm"
    print(f"check_fortran_interface: {len(c_headers.functions)} {macro} functions, "
          f"{len(c_headers.variables)} type objects, {constants}: "
          f"{module_path.name} matches {include_dir}")
    return 0


def main(argv):
    if len(argv) not in (3, 4):
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        return 2
    include_dir = pathlib.Path(argv[1])
    problems = check_module(include_dir, pathlib.Path(argv[2]), "IFPM_API")
    if len(argv) == 4:
        problems += check_module(include_dir, pathlib.Path(argv[3]), "IFPM_MPI_API")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
