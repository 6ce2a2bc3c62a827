// Steady buoyant (Boussinesq) incompressible SIMPLE solver whose velocity
// correction and momentum predictor use cell gradients of p_rgh and of the
// kinematic density, as simpleFoam does for p, rather than a reconstruction
// of face fluxes. Reads the fields and dictionaries of a
// buoyantBoussinesqSimpleFoam case.
#include "fvCFD.H"
#include "singlePhaseTransportModel.H"
#include "turbulentTransportModel.H"
#include "simpleControl.H"
#include "fvOptions.H"

int main(int argc, char *argv[])
{
    argList::addNote
    (
        "Steady Boussinesq buoyant solver, cell-gradient velocity correction"
    );
    #include "setRootCase.H"
    #include "createTime.H"
    #include "createMesh.H"
    #include "createControl.H"
    #include "createFields.H"
    #include "initContinuityErrs.H"

    turbulence->validate();

    while (simple.loop())
    {
        Info<< "Time = " << runTime.timeName() << nl << endl;

        // Momentum: the buoyancy and pressure forces as cell gradients.
        tmp<fvVectorMatrix> tUEqn
        (
            fvm::div(phi, U)
          + turbulence->divDevReff(U)
         ==
            fvOptions(U)
        );
        fvVectorMatrix& UEqn = tUEqn.ref();
        UEqn.relax();
        fvOptions.constrain(UEqn);
        if (simple.momentumPredictor())
        {
            solve(UEqn == -fvc::grad(p_rgh) - gh*fvc::grad(rhok));
            fvOptions.correct(U);
        }

        // Energy, then the kinematic density it sets.
        {
            alphat = turbulence->nut()/Prt;
            alphat.correctBoundaryConditions();
            const volScalarField alphaEff("alphaEff", turbulence->nu()/Pr + alphat);
            fvScalarMatrix TEqn
            (
                fvm::div(phi, T)
              - fvm::laplacian(alphaEff, T)
             ==
                fvOptions(T)
            );
            TEqn.relax();
            fvOptions.constrain(TEqn);
            TEqn.solve();
            fvOptions.correct(T);
            rhok = 1.0 - beta*(T - TRef);
        }

        // Pressure: face fluxes for continuity, cell gradients for U.
        {
            const volScalarField rAU("rAU", 1.0/UEqn.A());
            const surfaceScalarField rAUf("rAUf", fvc::interpolate(rAU));
            volVectorField HbyA(constrainHbyA(rAU*UEqn.H(), U, p_rgh));
            tUEqn.clear();

            const surfaceScalarField phig(-rAUf*ghf*fvc::snGrad(rhok)*mesh.magSf());
            surfaceScalarField phiHbyA("phiHbyA", fvc::flux(HbyA));
            adjustPhi(phiHbyA, U, p_rgh);
            phiHbyA += phig;
            constrainPressure(p_rgh, U, phiHbyA, rAUf);

            while (simple.correctNonOrthogonal())
            {
                fvScalarMatrix p_rghEqn
                (
                    fvm::laplacian(rAUf, p_rgh) == fvc::div(phiHbyA)
                );
                p_rghEqn.setReference(pRefCell, getRefCellValue(p_rgh, pRefCell));
                p_rghEqn.solve();
                if (simple.finalNonOrthogonalIter())
                {
                    phi = phiHbyA - p_rghEqn.flux();
                }
            }

            #include "continuityErrs.H"

            p_rgh.relax();
            U = HbyA - rAU*(fvc::grad(p_rgh) + gh*fvc::grad(rhok));
            U.correctBoundaryConditions();
            fvOptions.correct(U);

            p = p_rgh + rhok*gh;
            if (p_rgh.needReference())
            {
                p += dimensionedScalar
                (
                    "p",
                    p.dimensions(),
                    pRefValue - getRefCellValue(p, pRefCell)
                );
                p_rgh = p - rhok*gh;
            }
        }

        laminarTransport.correct();
        turbulence->correct();
        runTime.write();
        runTime.printExecutionTime(Info);
    }

    Info<< "End\n" << endl;
    return 0;
}
