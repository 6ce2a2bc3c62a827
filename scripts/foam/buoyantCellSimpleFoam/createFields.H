// The fields and constants of a buoyantBoussinesqSimpleFoam case.
const auto field = [&](const word& name)
{
    return IOobject
    (
        name, runTime.timeName(), mesh,
        IOobject::MUST_READ, IOobject::AUTO_WRITE
    );
};

Info<< "Reading T, p_rgh, U, alphat\n" << endl;
volScalarField T(field("T"), mesh);
volScalarField p_rgh(field("p_rgh"), mesh);
volVectorField U(field("U"), mesh);
volScalarField alphat(field("alphat"), mesh);

#include "createPhi.H"

singlePhaseTransportModel laminarTransport(U, phi);
const dimensionedScalar beta("beta", dimless/dimTemperature, laminarTransport);
const dimensionedScalar TRef("TRef", dimTemperature, laminarTransport);
const dimensionedScalar Pr("Pr", dimless, laminarTransport);
const dimensionedScalar Prt("Prt", dimless, laminarTransport);

autoPtr<incompressible::turbulenceModel> turbulence
(
    incompressible::turbulenceModel::New(U, phi, laminarTransport)
);

volScalarField rhok
(
    IOobject("rhok", runTime.timeName(), mesh),
    1.0 - beta*(T - TRef)
);

#include "readGravitationalAcceleration.H"
#include "readhRef.H"
#include "gh.H"

volScalarField p
(
    IOobject("p", runTime.timeName(), mesh, IOobject::NO_READ, IOobject::AUTO_WRITE),
    p_rgh + rhok*gh
);

label pRefCell = 0;
scalar pRefValue = 0.0;
setRefCell(p, p_rgh, simple.dict(), pRefCell, pRefValue);
if (p_rgh.needReference())
{
    p += dimensionedScalar("p", p.dimensions(), pRefValue - getRefCellValue(p, pRefCell));
}
mesh.setFluxRequired(p_rgh.name());

#include "createFvOptions.H"
