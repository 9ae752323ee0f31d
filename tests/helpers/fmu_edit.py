"""Test helper: copies of an FMU with an edited modelDescription.xml (broken variants for error paths)."""
import zipfile


def rewrite_md(src, dst, fn):
    """Copy an FMU with its modelDescription.xml passed through fn (str -> str)."""
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w") as zo:
        for item in zi.infolist():
            data = zi.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = fn(data.decode()).encode()
            zo.writestr(item, data)
    return dst
