"""usd-core's own UsdValidation over USD stages, in a fresh Python: the baseline that
`lacquer validate`'s USD speed is measured against (README, Speed and memory). Every
validator usd-core registers, in one ValidationContext, as `lacquer validate` runs them;
one line per error. Usage: .venv/bin/python tools/usd-validation.py STAGE..."""
import sys

from pxr import Usd, UsdValidation

validators = [v for v in UsdValidation.ValidationRegistry().GetOrLoadAllValidators() if not v.GetMetadata().isSuite]
for path in sys.argv[1:]:
    stage = Usd.Stage.Open(path, Usd.Stage.LoadAll)
    for e in UsdValidation.ValidationContext(validators).Validate(stage):
        print("%s\t%s\t%s" % (path, e.GetIdentifier(), e.GetMessage()))
